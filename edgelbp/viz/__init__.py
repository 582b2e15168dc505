"""Pictures of edgeLBP: codes on the surface, the rings of a vertex, the start-point field.

- :mod:`edgelbp.viz.colors`: the colormap of the codes (numpy and matplotlib data only);
- :mod:`edgelbp.viz.scene`: the geometry of each picture as numpy arrays, and Open3D meshes;
- :mod:`edgelbp.viz.render`: offscreen rendering to PNG and interactive Open3D viewers;
- :mod:`edgelbp.viz.plots`: the retrieval report's plots (matplotlib);
- :mod:`edgelbp.viz.cli`: the ``edgelbp view`` command.

Open3D is imported only by the functions that make a view (:func:`require_open3d`), so
``import edgelbp.viz`` works where Open3D or its system libraries are missing, and a view
there raises :class:`Open3DUnavailableError`, whose message says what to install. The names
below are imported lazily on first use.
"""

from __future__ import annotations

import importlib
from typing import Any

from ..errors import EdgeLBPError

__all__ = [
    "Open3DUnavailableError",
    "require_open3d",
    "INSTALL_HINT",
    "cli_command",
    # edgelbp.viz.render
    "Picture",
    "render_scene",
    "render_codes",
    "render_rings",
    "render_field",
    "show_codes",
    "show_rings",
    "show_field",
    "simplify",
    # edgelbp.viz.colors
    "code_table",
    "code_colors",
]

#: The Debian/Ubuntu packages Open3D's offscreen renderer needs (Mesa's software Vulkan).
SYSTEM_PACKAGES = (
    "libusb-1.0-0",
    "libgl1",
    "libegl1",
    "libgomp1",
    "libvulkan1",
    "mesa-vulkan-drivers",
)
#: What to install for the pictures, as printed when Open3D cannot be imported.
INSTALL_HINT = (
    "pip install 'open3d>=0.18'; on Debian/Ubuntu its system libraries too: "
    f"apt-get install {' '.join(SYSTEM_PACKAGES)}"
)


class Open3DUnavailableError(EdgeLBPError, ImportError):
    """Open3D (or a system library it loads) is missing; the message says what to install."""


def require_open3d() -> Any:
    """Import and return ``open3d``.

    Raises
    ------
    Open3DUnavailableError
        When Open3D is not installed, or is but cannot load its system libraries.
    """
    try:
        import open3d
    except ImportError as exc:
        missing_module = getattr(exc, "name", None) == "open3d" or "open3d" in str(exc).split()
        if missing_module or isinstance(exc, ModuleNotFoundError):
            raise Open3DUnavailableError(
                f"pictures need Open3D, which is not installed: {INSTALL_HINT}"
            ) from None
        raise Open3DUnavailableError(
            f"Open3D is installed but cannot load a system library ({_short(exc)}): {INSTALL_HINT}"
        ) from None
    except OSError as exc:  # a shared library Open3D opens with ctypes
        raise Open3DUnavailableError(
            f"Open3D is installed but cannot load a system library ({_short(exc)}): {INSTALL_HINT}"
        ) from None
    return open3d


def _short(exc: BaseException) -> str:
    return " ".join(str(exc).split())[:160]


def cli_command() -> Any:
    """The ``edgelbp view`` subcommand (see :mod:`edgelbp.cli`)."""
    from .cli import cli_command as _command

    return _command()


_LAZY = {
    "Picture": "render",
    "render_scene": "render",
    "render_codes": "render",
    "render_rings": "render",
    "render_field": "render",
    "show_codes": "render",
    "show_rings": "render",
    "show_field": "render",
    "simplify": "render",
    "code_table": "colors",
    "code_colors": "colors",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
