"""Progress bars: tqdm on stderr, drawn only when stderr is a terminal unless told otherwise.

One place for the bars of the CLI, the collections, localisation and the PyMeshLab filters, so
that they all go to stderr (never stdout, which may hold a result) and are switched the same way.
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
from typing import Any

from .errors import ParameterError


def bar(iterable: Any = None, *, disable: bool | None = None, **kwargs: Any) -> Any:
    """A tqdm bar on stderr; ``disable``: None draws it on a terminal only, True never, False
    always."""
    from tqdm import tqdm

    kwargs.setdefault("dynamic_ncols", True)
    return tqdm(iterable, file=sys.stderr, disable=disable, **kwargs)


def bar_factory(progress: bool | Callable[..., Any]) -> Callable[..., Any]:
    """The bar maker a ``progress=`` parameter asks for.

    True: :func:`bar` (on a terminal only); False: bars that draw nothing; a tqdm-like class or
    callable (``tqdm.notebook.tqdm``, a ``functools.partial`` of :func:`bar`): that one, called
    as tqdm is (an iterable, or ``total=``, ``desc=``, ``unit=``).
    """
    if isinstance(progress, bool):
        return functools.partial(bar, disable=None if progress else True)
    if not callable(progress):
        raise ParameterError(f"progress must be True, False or a tqdm-like class, got {progress!r}")
    return progress
