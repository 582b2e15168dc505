"""How every script ends: its exit code, or one line naming a problem with its data or options."""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import NoReturn

from edgelbp.errors import EdgeLBPError


def run(main: Callable[[], int | None]) -> NoReturn:
    """Run a script's ``main``: an EdgeLBPError (a dataset too small for the experiment, a bad
    option value) is said in one line on stderr with exit code 1, never as a traceback."""
    try:
        code = main()
    except EdgeLBPError as exc:
        sys.exit(f"{Path(sys.argv[0]).name}: {exc}")
    sys.exit(code)
