"""Offscreen rendering to PNG and interactive Open3D viewers of the three pictures.

Pictures are drawn by Open3D's OpenGL visualizer (``open3d.visualization.Visualizer``) in a
hidden window; on a Linux machine without a display Open3D falls back to an EGL offscreen
context on Mesa's software driver, so pictures render headless. (Open3D's Filament-based
``rendering.OffscreenRenderer`` also runs headless there, but on a busy 2-core machine its
frames took from 0.1 s to several minutes at random, and ``set_shadowing(False)`` hung it: too
unreliable for tests and scripts.) One hidden window is kept per process and reused.

Surfaces are drawn without the renderer's lights: with ``shading='unlit'`` every pixel of a
surface shows its vertex colour exactly, so a picture can be checked against the colormap;
``shading='lit'`` multiplies the vertex colours by a head light's diffuse term computed here
(:func:`shade`), which is the same on every machine. Pictures are rendered at twice the size and
averaged down (anti-aliasing; flat areas keep their exact colours). Captions and the colour
legend are drawn with matplotlib (Agg) around the rendered panels, so the PNG has exactly the
requested size.

Interactive viewers use ``open3d.visualization.VisualizerWithKeyCallback``:

========== ====================================================================
key        action
========== ====================================================================
``]``      next ring (codes: colour by it; rings: show it alone)
``[``      previous ring
``1``-``9`` that ring
``0``      rings picture: every ring again
``C``      toggle the mesh's original colours
``H``      Open3D's own help (mouse and the other keys)
========== ====================================================================
"""

from __future__ import annotations

import atexit
import contextlib
import io
import math
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ParameterError
from ..io import simplify_mesh as simplify  # the paper's resampling, a PyMeshLab edge
from . import colors as _colors
from . import require_open3d
from .scene import Scene, Shape, codes_scene, field_scene, rings_scene, to_open3d

__all__ = [
    "DEFAULT_SIZE",
    "Camera",
    "Panel",
    "Picture",
    "fit_camera",
    "shade",
    "render_scene",
    "render_codes",
    "render_rings",
    "render_field",
    "show_codes",
    "show_rings",
    "show_field",
    "CodesKeys",
    "simplify",
    "parse_size",
]

#: Default size of offscreen pictures (width, height), in pixels.
DEFAULT_SIZE = (480, 360)
#: Vertical field of view of the camera (degrees): mild perspective.
FIELD_OF_VIEW = 25.0
#: Pictures are rendered this many times larger, then averaged down.
SUPERSAMPLING = 2
_SHADINGS = ("lit", "unlit")


# --- camera --------------------------------------------------------------------------------


@dataclass(frozen=True)
class Camera:
    """A pinhole camera: ``eye`` looks at ``center`` with ``up``; vertical ``fov`` in degrees."""

    center: np.ndarray
    eye: np.ndarray
    up: np.ndarray
    fov: float

    def intrinsic(self, size: tuple[int, int]) -> np.ndarray:
        """3x3 pinhole matrix for a picture of ``size`` (pixel centres at integers)."""
        width, height = size
        f = 0.5 * height / math.tan(math.radians(self.fov) / 2)
        return np.array([[f, 0, width / 2 - 0.5], [0, f, height / 2 - 0.5], [0, 0, 1.0]])

    def extrinsic(self) -> np.ndarray:
        """4x4 world-to-camera matrix (x right, y down, z forward, as Open3D and OpenCV)."""
        forward = self.center - self.eye
        forward = forward / np.linalg.norm(forward)
        right = np.cross(forward, self.up)
        right = right / np.linalg.norm(right)
        down = np.cross(forward, right)
        rotation = np.stack([right, down, forward])
        out = np.eye(4)
        out[:3, :3] = rotation
        out[:3, 3] = -rotation @ self.eye
        return out


def fit_camera(
    points: ArrayLike,
    direction: ArrayLike,
    up: ArrayLike,
    size: tuple[int, int],
    fov: float = FIELD_OF_VIEW,
    margin: float = 0.04,
) -> Camera:
    """The camera looking along ``direction`` that frames every point with a margin.

    The eye is placed on the line through the centre of the points' extent (in the picture
    plane), at the smallest distance at which every point lies inside both the vertical and
    the horizontal field of view, shrunk by ``margin`` of the picture on each side.

    Parameters
    ----------
    points : (k, 3)
    direction : (3,)
        From the eye into the scene.
    up : (3,)
        Picture up (made orthogonal to ``direction``).
    size : (width, height)
    fov : float
        Vertical field of view in degrees.
    margin : float
        Fraction of the picture left free on each side.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(p) == 0 or not np.all(np.isfinite(p)):
        raise ParameterError("nothing to frame: the scene has no finite points")
    d = np.asarray(direction, float)
    d = d / np.linalg.norm(d)
    u = np.asarray(up, float) - np.dot(up, d) * d
    u = u / np.linalg.norm(u)
    right = np.cross(d, u)
    width, height = size
    tan_v = math.tan(math.radians(fov) / 2) * (1 - 2 * margin)
    tan_h = math.tan(math.radians(fov) / 2) * width / height * (1 - 2 * margin)
    xr, xu, z = p @ right, p @ u, p @ d
    # The centre of the extent, on the points' nearest plane.
    mid = 0.5 * (xr.min() + xr.max()) * right + 0.5 * (xu.min() + xu.max()) * u + z.min() * d
    x, y, depth = (p - mid) @ right, (p - mid) @ u, (p - mid) @ d
    extent = float(max(np.ptp(xr), np.ptp(xu), np.ptp(z), 1e-12))
    # Each point needs |x| <= tan_h (dist + depth) and |y| <= tan_v (dist + depth).
    dist = float(max(np.max(np.abs(x) / tan_h - depth), np.max(np.abs(y) / tan_v - depth), 0))
    dist = max(dist, 0.05 * extent)
    return Camera(mid + 0.5 * np.ptp(z) * d, mid - dist * d, u, float(fov))


def shade(shape: Shape, direction: ArrayLike, up: ArrayLike) -> Shape:
    """The shape with its colours multiplied by a head light's diffuse term.

    The light comes from the camera, a little from above; both sides of a surface are lit
    alike (ambient 0.3 + diffuse 0.7 |n . l|), so the picture shows the shape while a surface
    facing the camera keeps 90-100% of its colour.
    """
    d = np.asarray(direction, float)
    light = -d + 0.35 * np.asarray(up, float)
    light /= np.linalg.norm(light)
    n = shape.normals
    lam = np.abs(n @ light)
    lam[np.linalg.norm(n, axis=1) < 0.5] = 1.0  # no normal: unshaded
    factor = 0.3 + 0.7 * lam
    return shape.with_colors(shape.colors * factor[:, None])


# --- pictures ------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Panel:
    """Where a rendered view sits in a picture, and its camera (to map 3-D points to pixels).

    ``x``, ``y``: top-left pixel of the panel in the picture; ``intrinsic`` (3x3) and
    ``extrinsic`` (4x4, world to camera) at the panel's own resolution.
    """

    x: int
    y: int
    width: int
    height: int
    intrinsic: np.ndarray
    extrinsic: np.ndarray

    def project(self, points: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (column, row) of 3-D points in the whole picture, and depth.

        Returns
        -------
        pixels : ndarray of float64, shape (k, 2)
            Pixel (i, j) covers [i - 0.5, i + 0.5) x [j - 0.5, j + 0.5).
        depth : ndarray of float64, shape (k,)
            Distance in front of the camera (negative: behind it).
        """
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        cam = p @ self.extrinsic[:3, :3].T + self.extrinsic[:3, 3]
        uvw = cam @ self.intrinsic.T
        pix = uvw[:, :2] / uvw[:, 2:3]
        return pix + np.array([self.x, self.y]), cam[:, 2]


@dataclass(frozen=True, eq=False)
class Picture:
    """A rendered picture.

    Attributes
    ----------
    image : ndarray of uint8, shape (height, width, 3)
    panels : tuple of Panel
        The rendered views in it (one, or one per mesh of the field picture).
    info : tuple of dict
        What each panel's scene holds (counts, parameters).
    """

    image: np.ndarray
    panels: tuple[Panel, ...]
    info: tuple[dict, ...] = ()

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) in pixels."""
        return int(self.image.shape[1]), int(self.image.shape[0])

    def png_bytes(self) -> bytes:
        """The picture encoded as PNG."""
        from PIL import Image

        buffer = io.BytesIO()
        Image.fromarray(np.ascontiguousarray(self.image)).save(buffer, "PNG", optimize=True)
        return buffer.getvalue()

    def save(
        self,
        path: str | os.PathLike[str],
        *,
        inputs: Sequence[str | os.PathLike[str] | None] = (),
        force: bool = False,
    ) -> Path:
        """Write the picture as PNG, atomically.

        Never over one of ``inputs``, nor over an existing file unless ``force``.
        """
        from .._files import atomic_write_bytes
        from ..io import check_output_path

        out = check_output_path(path, inputs=inputs, force=force, suffix=".png")
        return atomic_write_bytes(out, self.png_bytes())


def parse_size(text: str | Sequence[int]) -> tuple[int, int]:
    """``'480x360'`` (or a pair) as (width, height), each in 16..4096."""
    if isinstance(text, str):
        parts = text.lower().replace("*", "x").split("x")
        try:
            w, h = (int(p) for p in parts)
        except ValueError:
            raise ParameterError(
                f"size must be WIDTHxHEIGHT in pixels, e.g. 480x360, got {text!r}"
            ) from None
    else:
        try:
            w, h = (int(x) for x in text)
        except (TypeError, ValueError):
            raise ParameterError(f"size must be (width, height) in pixels, got {text!r}") from None
    if not (16 <= w <= 4096 and 16 <= h <= 4096):
        raise ParameterError(f"size must be 16..4096 pixels each way, got {w}x{h}")
    return w, h


# --- the hidden window ---------------------------------------------------------------------

_STATE: dict[str, Any] = {"window": None, "size": None}


@contextlib.contextmanager
def _quiet_stderr() -> Iterator[None]:
    """Silence C-level stderr (EGL and GLFW notices about the missing display)."""
    try:
        fd = sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):
        yield
        return
    sys.stderr.flush()
    saved = os.dup(fd)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), fd)
        yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)


def _release() -> None:
    window = _STATE.get("window")
    if window is not None:
        window.clear_geometries()
        window.destroy_window()
    _STATE["window"] = None
    _STATE["size"] = None


atexit.register(_release)


def _window(size: tuple[int, int]) -> Any:
    o3d = require_open3d()
    if _STATE["window"] is not None and _STATE["size"] == tuple(size):
        return _STATE["window"]
    _release()
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    window = o3d.visualization.Visualizer()
    with _quiet_stderr():
        ok = window.create_window(
            window_name="edgelbp", width=int(size[0]), height=int(size[1]), visible=False
        )
    if not ok:
        from . import INSTALL_HINT, Open3DUnavailableError

        raise Open3DUnavailableError(
            f"Open3D {o3d.__version__} could not create an offscreen OpenGL context (no "
            f"display, and EGL is not available): {INSTALL_HINT}"
        )
    option = window.get_render_option()
    option.light_on = False
    option.mesh_show_back_face = True
    option.background_color = np.asarray(_colors.BACKGROUND, dtype=np.float64)
    _STATE["window"] = window
    _STATE["size"] = tuple(size)
    return window


def _render_one(scene: Scene, size: tuple[int, int], shading: str, background) -> tuple:
    """Render a scene at ``size``; returns (image, intrinsic, extrinsic) at that size."""
    if shading not in _SHADINGS:
        raise ParameterError(f"shading must be 'lit' or 'unlit', got {shading!r}")
    o3d = require_open3d()
    s = SUPERSAMPLING
    big = (size[0] * s, size[1] * s)
    window = _window(big)
    camera = fit_camera(scene.fit, scene.direction, scene.up, size)
    window.clear_geometries()
    window.get_render_option().background_color = _colors.as_rgb(background)
    try:
        for shape in scene.shapes.values():
            if shape.n_faces:
                if shading == "lit":
                    shape = shade(shape, scene.direction, scene.up)
                window.add_geometry(to_open3d(shape), reset_bounding_box=True)
        params = o3d.camera.PinholeCameraParameters()
        params.intrinsic = o3d.camera.PinholeCameraIntrinsic(big[0], big[1], camera.intrinsic(big))
        params.extrinsic = camera.extrinsic()
        control = window.get_view_control()
        if not control.convert_from_pinhole_camera_parameters(params, allow_arbitrary=True):
            raise ParameterError("Open3D refused the camera: report this as a bug")
        window.poll_events()
        buffer = np.asarray(window.capture_screen_float_buffer(do_render=True))
    finally:
        window.clear_geometries()
    image = buffer.reshape(size[1], s, size[0], s, 3).mean(axis=(1, 3))
    image = np.clip(np.rint(image * 255.0), 0, 255).astype(np.uint8)
    return image, camera.intrinsic(size), camera.extrinsic()


def render_scene(
    scene: Scene,
    size: tuple[int, int] | str = DEFAULT_SIZE,
    *,
    shading: str = "lit",
    background: ArrayLike = _colors.BACKGROUND,
) -> Picture:
    """Render one scene offscreen.

    Parameters
    ----------
    scene : Scene
        From :mod:`edgelbp.viz.scene`.
    size : (width, height) or 'WxH'
    shading : {'lit', 'unlit'}
        'unlit' shows the vertex colours exactly, 'lit' shades them with a head light.
    background : RGB

    Returns
    -------
    Picture
    """
    size = parse_size(size)
    image, intrinsic, extrinsic = _render_one(scene, size, shading, background)
    return Picture(image, (Panel(0, 0, size[0], size[1], intrinsic, extrinsic),), (scene.info,))


# --- composing panels, captions and legends (matplotlib) -------------------------------------


def _compose(
    size: tuple[int, int],
    images: Sequence[tuple[np.ndarray, int, int]],
    draw: Callable[[Any], None] | None = None,
    background: ArrayLike = _colors.BACKGROUND,
) -> np.ndarray:
    """Place images at pixel offsets (top-left) on a canvas of ``size`` and draw on it."""
    from matplotlib.figure import Figure

    width, height = size
    dpi = 100
    fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi, facecolor=_colors.as_rgb(background))
    for image, x, y in images:
        # figimage places pixels unresampled; its origin is the bottom-left corner.
        fig.figimage(image, xo=x, yo=height - y - image.shape[0], origin="upper")
    if draw is not None:
        draw(fig)
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    out = np.asarray(canvas.buffer_rgba())[..., :3].copy()
    if out.shape[:2] != (height, width):  # pragma: no cover  (rounding of odd sizes)
        fixed = np.full((height, width, 3), 255, np.uint8)
        h, w = min(height, out.shape[0]), min(width, out.shape[1])
        fixed[:h, :w] = out[:h, :w]
        out = fixed
    return out


def _legend_width(size: tuple[int, int]) -> int:
    return max(44, min(72, size[0] // 8))


def _draw_legend(samples: int, colormap: str, size: tuple[int, int], ring: int) -> Callable:
    def draw(fig: Any) -> None:
        width, height = size
        lw = _legend_width(size)
        table = _colors.code_table(samples, colormap)
        top, bottom = 0.16 * height, 0.2 * height
        bar = np.linspace(height - bottom, top, samples + 2)
        x0 = (width - lw + 6) / width
        bw = 12 / width
        for m in range(samples + 1):
            y0 = 1 - bar[m] / height
            fig.patches.append(_rect(fig, x0, y0, bw, (bar[m] - bar[m + 1]) / height, table[m]))
        grey_y = 1 - (height - 0.08 * height) / height
        fig.patches.append(_rect(fig, x0, grey_y, bw, 10 / height, _colors.NOT_ADMISSIBLE_GREY))
        fs = 7 if height < 300 else 8
        for m in sorted({0, samples // 2, samples}):
            y = 1 - 0.5 * (bar[m] + bar[m + 1]) / height
            fig.text(x0 + bw + 3 / width, y, str(m), fontsize=fs, va="center")
        fig.text(x0 + bw + 3 / width, grey_y + 5 / height, "n/a", fontsize=fs, va="center")
        fig.text(x0, 1 - 0.5 * top / height, f"ring {ring}", fontsize=fs, va="center")

    return draw


def _rect(fig: Any, x: float, y: float, w: float, h: float, color) -> Any:
    from matplotlib.patches import Rectangle

    return Rectangle((x, y), w, h, transform=fig.transFigure, facecolor=color, edgecolor="none")


# --- the three pictures, offscreen ---------------------------------------------------------


def render_codes(
    vertices: ArrayLike,
    faces: ArrayLike,
    result: Any,
    ring: int | None = None,
    *,
    size: tuple[int, int] | str = DEFAULT_SIZE,
    shading: str = "lit",
    legend: bool = True,
    colormap: str = _colors.DEFAULT_COLORMAP,
    direction: ArrayLike | None = None,
    up: ArrayLike | None = None,
) -> Picture:
    """The mesh coloured by the edgeLBP code of one ring, rendered offscreen.

    Parameters
    ----------
    vertices, faces
        The mesh.
    result : EdgeLBPResult
        Its codes (:func:`edgelbp.edge_lbp`).
    ring : int, optional
        1..rings, default the largest.
    size : (width, height) or 'WxH'
    shading : {'lit', 'unlit'}
    legend : bool
        A colour legend (codes 0..P, grey 'n/a') in a strip at the right.
    colormap : str
    direction, up : (3,), optional
        Viewpoint (default: the mesh's axis of least extent, see
        :func:`edgelbp.viz.scene.view_direction`).

    Returns
    -------
    Picture
        Of exactly ``size``.
    """
    size = parse_size(size)
    scene = codes_scene(
        vertices,
        faces,
        result.values,
        result.samples,
        ring,
        colormap=colormap,
        direction=direction,
        up=up,
    )
    if not legend:
        return render_scene(scene, size, shading=shading)
    panel = (size[0] - _legend_width(size), size[1])
    image, intrinsic, extrinsic = _render_one(scene, panel, shading, _colors.BACKGROUND)
    out = _compose(
        size,
        [(image, 0, 0)],
        _draw_legend(int(result.samples), colormap, size, scene.info["ring"]),
    )
    return Picture(out, (Panel(0, 0, panel[0], panel[1], intrinsic, extrinsic),), (scene.info,))


def render_rings(
    vertices: ArrayLike,
    faces: ArrayLike,
    geometry: Any,
    colors: ArrayLike | None = None,
    *,
    size: tuple[int, int] | str = DEFAULT_SIZE,
    shading: str = "lit",
    extent: float = 1.5,
    wireframe: bool = True,
) -> Picture:
    """The rings of one vertex (the paper's figure of concentric rings), offscreen.

    Parameters
    ----------
    vertices, faces
        The mesh.
    geometry : RingGeometry
        :func:`edgelbp.ring_geometry` of the vertex.
    colors : (n, 3|4), optional
        The mesh's colours (lightened under the overlays).
    size, shading
        As in :func:`render_codes`.
    extent : float
        Half-width of the view in units of the largest ring's radius.
    wireframe : bool
        Draw the mesh edges around the vertex.
    """
    scene = rings_scene(vertices, faces, geometry, colors, extent=extent, wireframe=wireframe)
    return render_scene(scene, size, shading=shading)


def render_field(
    meshes: Sequence[tuple[ArrayLike, ArrayLike, ArrayLike | None]],
    results: Sequence[Any],
    labels: Sequence[str] | None = None,
    *,
    size: tuple[int, int] | str = (960, 360),
    shading: str = "lit",
    detail: float | None = None,
    centre: ArrayLike | None = None,
    length: float | Sequence[float] | None = None,
) -> Picture:
    """The start-point field of several resolutions of one surface, side by side.

    One panel per mesh, each captioned (default: its vertex count), all seen from the same
    viewpoint; every admissible vertex (within ``detail`` of ``centre`` when given) gets an
    arrow toward its start point (the paper's figure of ring stability).

    Parameters
    ----------
    meshes : sequence of (vertices, faces, colors or None)
    results : sequence of EdgeLBPResult
    labels : sequence of str, optional
    size : (width, height) or 'WxH'
        The whole picture.
    shading : {'lit', 'unlit'}
    detail, centre, length
        See :func:`edgelbp.viz.scene.field_scene`.

    Returns
    -------
    Picture
        One panel per mesh; ``info[i]['n_arrows']`` arrows in panel i.
    """
    size = parse_size(size)
    scenes = field_scene(meshes, results, labels, detail=detail, centre=centre, length=length)
    k = len(scenes)
    caption = max(16, min(28, size[1] // 14))
    pw, ph = size[0] // k, size[1] - caption
    if pw < 16 or ph < 16:
        raise ParameterError(f"size {size[0]}x{size[1]} is too small for {k} panels")
    placed, panels = [], []
    for i, scene in enumerate(scenes):
        image, intrinsic, extrinsic = _render_one(scene, (pw, ph), shading, _colors.BACKGROUND)
        x = i * pw + (size[0] - k * pw) // 2
        placed.append((image, x, caption))
        panels.append(Panel(x, caption, pw, ph, intrinsic, extrinsic))

    def draw(fig: Any) -> None:
        fs = 8 if size[1] < 300 else 10
        for scene, panel in zip(scenes, panels, strict=True):
            fig.text(
                (panel.x + panel.width / 2) / size[0],
                1 - 0.55 * caption / size[1],
                scene.title,
                ha="center",
                va="center",
                fontsize=fs,
            )

    out = _compose(size, placed, draw)
    return Picture(out, tuple(panels), tuple(s.info for s in scenes))


# --- simplification (for the field picture) ------------------------------------------------


# --- interactive viewers -------------------------------------------------------------------


def _need_display() -> None:
    # Without a display Open3D falls back to an invisible EGL context and run() never returns.
    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        raise ParameterError(
            "no display to open a window on (DISPLAY is not set): render to a file instead "
            "with --png OUT.png (Python: the render_* functions)"
        )


class _Window:
    """An Open3D key-callback window over named shapes that can be recoloured and hidden."""

    def __init__(self, title: str, size: tuple[int, int]) -> None:
        _need_display()
        o3d = require_open3d()
        self._o3d = o3d
        self.vis = o3d.visualization.VisualizerWithKeyCallback()
        if not self.vis.create_window(window_name=title, width=size[0], height=size[1]):
            raise ParameterError(
                "Open3D could not open a window: render to a file with --png OUT.png"
            )
        option = self.vis.get_render_option()
        option.mesh_show_back_face = True
        option.background_color = np.asarray(_colors.BACKGROUND)
        self.geometries: dict[str, Any] = {}
        self.visible: dict[str, bool] = {}

    def add(self, name: str, shape: Shape, reset: bool = True) -> None:
        if shape.n_faces == 0:
            return
        self.geometries[name] = to_open3d(shape)
        self.vis.add_geometry(self.geometries[name], reset_bounding_box=reset)
        self.visible[name] = True

    def recolor(self, name: str, colors: np.ndarray) -> None:
        geometry = self.geometries[name]
        geometry.vertex_colors = self._o3d.utility.Vector3dVector(np.clip(colors, 0, 1))
        self.vis.update_geometry(geometry)

    def show(self, name: str, visible: bool) -> None:
        if name not in self.geometries or self.visible[name] == visible:
            return
        if visible:
            self.vis.add_geometry(self.geometries[name], reset_bounding_box=False)
        else:
            self.vis.remove_geometry(self.geometries[name], reset_bounding_box=False)
        self.visible[name] = visible

    def look(self, scene_direction: np.ndarray, up: np.ndarray, centre: np.ndarray) -> None:
        control = self.vis.get_view_control()
        control.set_front(-np.asarray(scene_direction, float))
        control.set_up(np.asarray(up, float))
        control.set_lookat(np.asarray(centre, float))

    def keys(self, bindings: dict[str, Callable[[], str | None]]) -> None:
        for key, action in bindings.items():

            def callback(vis: Any, action: Callable[[], str | None] = action) -> bool:
                message = action()
                if message:
                    print(message, flush=True)
                return True

            self.vis.register_key_callback(ord(key), callback)

    def run(self) -> None:
        try:
            self.vis.run()
        finally:
            self.vis.destroy_window()


class CodesKeys:
    """What the keys of the codes viewer do: pick the ring, toggle the original colours.

    Parameters
    ----------
    values : (n, rings) codes; samples : P; colors : (n, 3|4) original colours or None.
    """

    def __init__(
        self,
        values: ArrayLike,
        samples: int,
        colors: ArrayLike | None = None,
        ring: int | None = None,
        colormap: str = _colors.DEFAULT_COLORMAP,
    ) -> None:
        self.values = np.asarray(values)
        self.samples = int(samples)
        self.rings = int(self.values.shape[1])
        self.original = None if colors is None else np.asarray(colors, float)[:, :3]
        self.colormap = colormap
        self.ring = self.rings if ring is None else int(ring)
        if not 1 <= self.ring <= self.rings:
            raise ParameterError(f"ring must lie in 1..{self.rings}, got {ring}")
        self.showing_original = False

    def colors(self) -> np.ndarray:
        """The mesh colours for the current state."""
        if self.showing_original and self.original is not None:
            return self.original
        return _colors.code_colors(self.values[:, self.ring - 1], self.samples, self.colormap)

    def select(self, ring: int) -> str:
        if 1 <= ring <= self.rings:
            self.ring = ring
            self.showing_original = False
        return self.status()

    def step(self, delta: int) -> str:
        return self.select((self.ring - 1 + delta) % self.rings + 1)

    def toggle(self) -> str:
        if self.original is None:
            return "the mesh has no colours of its own"
        self.showing_original = not self.showing_original
        return self.status()

    def status(self) -> str:
        if self.showing_original:
            return "original colours (C: back to the codes)"
        n_adm = int(np.sum(self.values[:, self.ring - 1] >= 0))
        return (
            f"ring {self.ring} of {self.rings}: codes 0..{self.samples}, "
            f"{n_adm:,} admissible vertices ([ ] or 1-9: ring, C: original colours)"
        )


def show_codes(
    vertices: ArrayLike,
    faces: ArrayLike,
    result: Any,
    ring: int | None = None,
    colors: ArrayLike | None = None,
    *,
    size: tuple[int, int] | str = (1024, 768),
    colormap: str = _colors.DEFAULT_COLORMAP,
    title: str = "edgeLBP codes",
) -> None:
    """Open a window with the mesh coloured by its codes; keys switch ring and toggle colours.

    Keys: ``]``/``[`` next/previous ring, ``1``-``9`` that ring, ``C`` the original colours.
    """
    scene = codes_scene(vertices, faces, result.values, result.samples, ring, colormap=colormap)
    state = CodesKeys(result.values, result.samples, colors, scene.info["ring"], colormap)
    window = _Window(title, parse_size(size))
    window.add("mesh", scene.shapes["mesh"].with_colors(state.colors()))
    window.look(scene.direction, scene.up, scene.fit.mean(axis=0))

    def apply(message: str) -> str:
        window.recolor("mesh", state.colors())
        return message

    bindings: dict[str, Callable[[], str | None]] = {
        "]": lambda: apply(state.step(1)),
        "[": lambda: apply(state.step(-1)),
        "C": lambda: apply(state.toggle()),
    }
    for k in range(1, min(9, state.rings) + 1):
        bindings[str(k)] = lambda k=k: apply(state.select(k))
    window.keys(bindings)
    print(state.status(), flush=True)
    window.run()


def show_rings(
    vertices: ArrayLike,
    faces: ArrayLike,
    geometry: Any,
    colors: ArrayLike | None = None,
    *,
    size: tuple[int, int] | str = (1024, 768),
    title: str = "edgeLBP rings",
) -> None:
    """Open a window with the rings of one vertex; keys show one ring at a time.

    Keys: ``]``/``[`` next/previous ring alone, ``1``-``9`` that ring, ``0`` every ring,
    ``C`` toggle the mesh's original colours (against the lightened ones).
    """
    scene = rings_scene(vertices, faces, geometry, colors)
    plain = rings_scene(vertices, faces, geometry, colors, tint=0.0, wireframe=False)
    rings = len(geometry.polylines)
    window = _Window(title, parse_size(size))
    for name, shape in scene.shapes.items():
        window.add(name, shape, reset=name == "mesh")
    window.look(scene.direction, scene.up, scene.fit.mean(axis=0))
    state = {"ring": 0, "original": False}

    def show_ring(k: int) -> str:
        state["ring"] = k
        for j in range(1, rings + 1):
            window.show(f"ring{j}", k in (0, j))
            window.show(f"samples{j}", k in (0, j))
        if k == 0:
            return f"all {rings} rings: codes {list(map(int, geometry.values))}"
        return (
            f"ring {k} of {rings} (radius {geometry.radii[k - 1]:.4g}): code "
            f"{int(geometry.values[k - 1])}, bits "
            + "".join("1" if b else "0" for b in geometry.bits[k - 1])
        )

    def toggle() -> str:
        state["original"] = not state["original"]
        source = plain if state["original"] else scene
        window.recolor("mesh", source.shapes["mesh"].colors)
        return "original colours" if state["original"] else "lightened colours"

    bindings: dict[str, Callable[[], str | None]] = {
        "]": lambda: show_ring(state["ring"] % rings + 1),
        "[": lambda: show_ring((state["ring"] - 2) % rings + 1),
        "0": lambda: show_ring(0),
        "C": toggle,
    }
    for k in range(1, min(9, rings) + 1):
        bindings[str(k)] = lambda k=k: show_ring(k)
    window.keys(bindings)
    print(show_ring(0), flush=True)
    window.run()


def show_field(
    meshes: Sequence[tuple[ArrayLike, ArrayLike, ArrayLike | None]],
    results: Sequence[Any],
    labels: Sequence[str] | None = None,
    *,
    size: tuple[int, int] | str = (1280, 600),
    detail: float | None = None,
    centre: ArrayLike | None = None,
    title: str = "edgeLBP start-point field",
) -> None:
    """Open a window with the start-point fields of several meshes side by side.

    Keys: ``C`` toggles the meshes between their colours and plain grey (arrows stand out).
    """
    scenes = field_scene(meshes, results, labels, detail=detail, centre=centre)
    right = np.cross(scenes[0].direction, scenes[0].up)
    widths = [float(np.ptp(s.fit @ right)) for s in scenes]
    gap = 0.15 * max(widths)
    window = _Window(title, parse_size(size))
    offset = 0.0
    greys = {}
    centres = []
    for i, scene in enumerate(scenes):
        shift = (offset - float(np.min(scene.fit @ right))) * right
        mesh = scene.shapes["mesh"].translated(shift)
        window.add(f"mesh{i}", mesh)
        window.add(f"arrows{i}", scene.shapes["arrows"].translated(shift))
        greys[f"mesh{i}"] = (mesh.colors, np.full_like(mesh.colors, 0.8))
        centres.append(scene.fit.mean(axis=0) + shift)
        offset += widths[i] + gap
        print(f"panel {i + 1}: {scene.title}, {scene.info['n_arrows']:,} arrows", flush=True)
    window.look(scenes[0].direction, scenes[0].up, np.mean(centres, axis=0))
    state = {"grey": False}

    def toggle() -> str:
        state["grey"] = not state["grey"]
        for name, (own, grey) in greys.items():
            window.recolor(name, grey if state["grey"] else own)
        return "plain grey meshes" if state["grey"] else "mesh colours"

    window.keys({"C": toggle})
    window.run()
