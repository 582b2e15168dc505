"""``import edgelbp.plugin`` registers the edgeLBP filters on ``pymeshlab.MeshSet``.

The filters live in the package ``pymeshlab_edgelbp`` (folder ``plugin/`` of the repository,
installed beside ``edgelbp``); this module re-exports it. When ``edgelbp`` itself is imported
from a source checkout, the package is loaded from ``plugin/`` next to it, so that the checkout
never runs an older installed copy of the filters.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

_CHECKOUT = Path(__file__).resolve().parent.parent / "plugin" / "pymeshlab_edgelbp"


def _load_from_checkout() -> None:
    package = _CHECKOUT
    spec = importlib.util.spec_from_file_location(
        "pymeshlab_edgelbp",
        package / "__init__.py",
        submodule_search_locations=[str(package)],
    )
    if spec is None or spec.loader is None or not package.is_dir():
        raise ImportError(
            "the edgeLBP PyMeshLab plugin (package pymeshlab_edgelbp) is not installed: "
            "pip install edgelbp"
        )
    module = importlib.util.module_from_spec(spec)
    sys.modules["pymeshlab_edgelbp"] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules["pymeshlab_edgelbp"]
        raise


if "pymeshlab_edgelbp" not in sys.modules and (
    _CHECKOUT.is_dir() or importlib.util.find_spec("pymeshlab_edgelbp") is None
):
    _load_from_checkout()

from pymeshlab_edgelbp import *  # noqa: E402, F403
from pymeshlab_edgelbp import __all__  # noqa: E402, F401
