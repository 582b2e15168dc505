"""Pictures of localisation (:func:`edgelbp.locate`): the distance map, the region, the truth.

Colours are numpy only (:func:`distance_colors`, :func:`region_colors`); :func:`render_locate`
renders the panels side by side offscreen (Open3D) with a caption each, and
:func:`show_locate` opens a window where a key switches between them.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ParameterError
from . import colors as _colors

__all__ = ["distance_colors", "region_colors", "locate_panels", "render_locate", "show_locate"]

#: Colour of the region's vertices (the rest is shown lighter, or in the mesh's colours).
REGION_COLOR = (0.93, 0.42, 0.10)
OUTSIDE_COLOR = (0.82, 0.82, 0.84)
DISTANCE_COLORMAP = "viridis"
CAPTION_HEIGHT = 24  # pixels above each panel


def distance_colors(
    distance: ArrayLike, colormap: str = DISTANCE_COLORMAP, vmax: float | None = None
) -> np.ndarray:
    """RGB (n, 3): near the query (small distance) bright, far dark; NaN grey.

    The ramp spans [min, max] of the finite distances (``vmax`` caps the upper end).
    """
    from matplotlib import colormaps

    d = np.asarray(distance, dtype=np.float64)
    if d.ndim != 1:
        raise ParameterError(f"distance must be one value per vertex, got shape {d.shape}")
    out = np.tile(np.asarray(_colors.NOT_ADMISSIBLE_GREY, float)[:3], (len(d), 1))
    ok = np.isfinite(d)
    if ok.any():
        lo = float(d[ok].min())
        hi = float(d[ok].max()) if vmax is None else float(vmax)
        t = np.clip((d[ok] - lo) / max(hi - lo, 1e-12), 0.0, 1.0)
        out[ok] = colormaps[colormap](1.0 - t)[:, :3]
    return out


def region_colors(region: ArrayLike, colors: ArrayLike | None = None) -> np.ndarray:
    """RGB (n, 3): the region in orange; the rest light grey, or its own colours faded."""
    r = np.asarray(region, dtype=bool)
    if r.ndim != 1:
        raise ParameterError(f"region must be one flag per vertex, got shape {r.shape}")
    if colors is None:
        out = np.tile(np.asarray(OUTSIDE_COLOR), (len(r), 1))
    else:
        from .scene import _rgb_per_vertex

        out = _colors.lighten(_rgb_per_vertex(colors, len(r)), 0.6)
    out[r] = REGION_COLOR
    return out


def locate_panels(
    distance: ArrayLike,
    region: ArrayLike,
    *,
    truth: ArrayLike | None = None,
    colors: ArrayLike | None = None,
) -> list[tuple[str, np.ndarray]]:
    """(caption, per-vertex RGB) of each panel: colours (if any), distance, region, truth."""
    panels = []
    if colors is not None:
        from .scene import _rgb_per_vertex

        panels.append(("mesh", _rgb_per_vertex(colors, len(np.asarray(region)))))
    panels.append(("distance to the query", distance_colors(distance)))
    panels.append(("region", region_colors(region)))
    if truth is not None:
        panels.append(("ground truth", region_colors(truth)))
    return panels


def render_locate(
    vertices: ArrayLike,
    faces: ArrayLike,
    distance: ArrayLike,
    region: ArrayLike,
    *,
    truth: ArrayLike | None = None,
    colors: ArrayLike | None = None,
    panel_size: tuple[int, int] = (320, 320),
    shading: str = "lit",
    direction: ArrayLike | None = None,
    up: ArrayLike | None = None,
    captions: Sequence[str] | None = None,
) -> Any:
    """The panels of :func:`locate_panels` side by side, rendered offscreen, captioned.

    Parameters
    ----------
    vertices, faces
        The mesh.
    distance, region : array_like, shape (n,)
        ``LocateResult.distance`` and ``.region``.
    truth : array_like of bool, shape (n,), optional
        A ground-truth region, shown last.
    colors : array_like, optional
        The mesh's colours, shown first.
    panel_size : (width, height)
    shading : {'lit', 'unlit'}
    direction, up : (3,), optional
        Viewpoint (default :func:`edgelbp.viz.scene.view_direction`).
    captions : sequence of str, optional
        Replace the default captions.

    Returns
    -------
    edgelbp.viz.render.Picture
    """
    from .render import Panel, Picture, _compose, _render_one
    from .scene import Scene, _camera_axes, mesh_shape

    base = mesh_shape(vertices, faces)
    n = base.n_vertices
    for name, a in (("distance", distance), ("region", region), ("truth", truth)):
        if a is not None and np.shape(a) != (n,):
            raise ParameterError(f"{name} must have one value per vertex ({n}), got {np.shape(a)}")
    panels = locate_panels(distance, region, truth=truth, colors=colors)
    if captions is not None:
        panels = [(c, rgb) for c, (_, rgb) in zip(captions, panels, strict=True)]
    d, u = _camera_axes(base, direction, up)
    w, h = panel_size
    caption_h = CAPTION_HEIGHT
    images, placed = [], []
    for i, (_, rgb) in enumerate(panels):
        scene = Scene({"mesh": base.with_colors(rgb)}, base.vertices, d, u)
        image, intrinsic, extrinsic = _render_one(scene, (w, h), shading, _colors.BACKGROUND)
        images.append((image, i * w, caption_h))
        placed.append(Panel(i * w, caption_h, w, h, intrinsic, extrinsic))
    size = (w * len(panels), h + caption_h)

    def draw(fig: Any) -> None:
        for i, (caption, _) in enumerate(panels):
            fig.text(
                (i + 0.5) * w / size[0],
                1 - 0.5 * caption_h / size[1],
                caption,
                ha="center",
                va="center",
                fontsize=9,
            )

    out = _compose(size, images, draw)
    info = {"panels": [c for c, _ in panels], "n_region": int(np.sum(region))}
    return Picture(out, tuple(placed), (info,))


def show_locate(
    vertices: ArrayLike,
    faces: ArrayLike,
    distance: ArrayLike,
    region: ArrayLike,
    colors: ArrayLike | None = None,
    *,
    size: tuple[int, int] | str = (1024, 768),
    title: str = "edgeLBP localisation",
) -> None:
    """A window with the distance map; ``D`` distance, ``R`` region, ``C`` the mesh's colours."""
    from .render import _Window, parse_size
    from .scene import mesh_shape, view_direction

    shape = mesh_shape(vertices, faces)
    panels = dict(locate_panels(distance, region, colors=colors))
    window = _Window(title, parse_size(size))
    window.add("mesh", shape.with_colors(panels["distance to the query"]))
    d, u = view_direction(shape.vertices, shape.normals)
    window.look(d, u, shape.vertices.mean(axis=0))

    def switch(name: str) -> str | None:
        if name not in panels:
            return None
        window.recolor("mesh", panels[name])
        return name

    window.keys(
        {
            "D": lambda: switch("distance to the query"),
            "R": lambda: switch("region"),
            "C": lambda: switch("mesh"),
        }
    )
    print("D: distance to the query, R: region, C: the mesh's colours", flush=True)
    window.run()
