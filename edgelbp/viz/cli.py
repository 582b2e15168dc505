"""The ``edgelbp view`` command: the codes, the rings or the start-point field of a mesh.

In a window (Open3D) by default, or rendered offscreen to a PNG with ``--png``. Open3D is
imported only when the command runs, so the rest of ``edgelbp`` works without it; where it is
missing the command stops with one line saying what to install.
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from ..errors import ParameterError

__all__ = ["cli_command", "default_vertex", "PICTURES", "DEFAULT_FRACTIONS"]

PICTURES = ("codes", "rings", "field", "locate")
#: Simplified copies of the field picture, as fractions of the mesh's vertices: the paper's
#: 40K, 16K and 8K vertices are the mesh and 40% and 20% of it.
DEFAULT_FRACTIONS = (0.4, 0.2)


def _arguments(parser: argparse.ArgumentParser) -> None:
    from ..cli import _add_parameters
    from .colors import DEFAULT_COLORMAP, PERCEPTUAL_COLORMAPS

    parser.add_argument(
        "mesh", help="input mesh (PLY, OBJ, OFF, STL, ... anything PyMeshLab reads)"
    )
    parser.add_argument(
        "--picture",
        "-p",
        choices=PICTURES,
        default="codes",
        help="codes: the mesh coloured by its codes (default); rings: the rings of one vertex; "
        "field: arrows toward the start points, on the mesh and two simplified copies; "
        "locate: the distance to --query and the region (edgelbp locate)",
    )
    parser.add_argument(
        "--png",
        metavar="OUT.png",
        default=None,
        help="render offscreen to this PNG instead of opening a window",
    )
    parser.add_argument(
        "--size", default=None, help="picture size WIDTHxHEIGHT (default 480x360; field 960x360)"
    )
    parser.add_argument("--ring", type=int, default=None, help="ring shown (default: largest)")
    parser.add_argument(
        "--vertex",
        type=int,
        default=None,
        help="rings: the vertex (default: an admissible vertex facing the camera near the middle "
        "of the picture); field: the centre of --detail",
    )
    _add_parameters(parser)
    view = parser.add_argument_group("picture options")
    view.add_argument(
        "--shading",
        choices=("lit", "unlit"),
        default="lit",
        help="lit: the colours shaded by a head light (default); unlit: the colours exactly",
    )
    view.add_argument(
        "--colormap",
        choices=PERCEPTUAL_COLORMAPS,
        default=DEFAULT_COLORMAP,
        help="colormap of the codes (default viridis; grey: not admissible)",
    )
    view.add_argument("--no-legend", action="store_true", help="codes: no colour legend")
    view.add_argument(
        "--targets",
        type=int,
        nargs=2,
        metavar="N",
        default=None,
        help="field: vertex counts of the two simplified copies (default 40%% and 20%% of "
        "the mesh's)",
    )
    view.add_argument(
        "--detail",
        default=None,
        help="field: show only a ball of this radius (length or %% of the bounding-box "
        "diagonal) around --vertex, or the centre of the mesh",
    )
    where = parser.add_argument_group("locate picture (edgelbp locate's options)")
    where.add_argument(
        "--query", default=None, help="locate: the sample mesh or descriptor .npz sought"
    )
    where.add_argument(
        "--window", default=None, help="locate: window radius, a length or %% (default 3 radii)"
    )
    parser.add_argument("--force", "-f", action="store_true", help="replace an existing PNG")


def default_vertex(result: Any, vertices: np.ndarray, faces: np.ndarray) -> int:
    """An admissible vertex near the middle of the codes picture, whose largest ring mixes bits.

    Among the admissible vertices that face the default camera of the codes picture
    (:func:`edgelbp.viz.scene.view_direction`), the one nearest the centre of the picture;
    vertices whose largest ring has both bits are preferred.
    """
    from ..mesh import vertex_normals
    from .scene import view_direction

    adm = np.flatnonzero(result.admissible)
    if adm.size == 0:
        raise ParameterError("no vertex is admissible: use a smaller --radius")
    normals = vertex_normals(vertices, faces)
    direction, _ = view_direction(vertices, normals)
    facing = adm[normals[adm] @ -direction > 0.5]
    pool = facing if facing.size else adm
    last = np.asarray(result.values)[pool, -1]
    mixed = pool[(last > 0) & (last < result.samples)]
    pool = mixed if mixed.size else pool
    centre = 0.5 * (vertices.min(axis=0) + vertices.max(axis=0))
    offset = vertices[pool] - centre
    in_plane = offset - np.outer(offset @ direction, direction)
    return int(pool[np.argmin(np.linalg.norm(in_plane, axis=1))])


def _radius(args: argparse.Namespace, mesh: Any) -> float:
    from ..radius import parse_radius

    return parse_radius(args.radius).resolve(mesh.vertices)


def _codes(mesh: Any, args: argparse.Namespace, radius: float) -> Any:
    from ..cli import _progress, _say
    from ..io import compute_codes

    codes = compute_codes(
        mesh,
        radius=radius,
        rings=args.rings,
        samples=args.samples,
        signal=args.signal,
        hole_tolerance=args.hole_tolerance,
        progress=_progress,  # minutes on a mesh of some 100K vertices
    )
    for warning in codes.warnings:
        _say(warning)
    return codes


def _run(args: argparse.Namespace) -> int:
    from ..cli import _check_parameters, _say
    from ..io import check_output_path, load_mesh
    from . import render, require_open3d

    _check_parameters(args)
    require_open3d()  # before any work: where Open3D is missing, say so at once
    out = None
    if args.png is not None:
        out = check_output_path(args.png, inputs=[args.mesh], force=args.force, suffix=".png")
    else:
        render._need_display()
    default_size = (960, 360) if args.picture == "field" else render.DEFAULT_SIZE
    if args.png is None:
        default_size = (1280, 600) if args.picture == "field" else (1024, 768)
    size = render.parse_size(args.size) if args.size else default_size
    if args.ring is not None and not 1 <= args.ring <= args.rings:
        raise ParameterError(f"--ring must lie in 1..{args.rings}, got {args.ring}")
    if (args.picture == "locate") != (args.query is not None):
        raise ParameterError("--picture locate needs --query, and --query is for it only")
    if args.picture != "field" and (args.targets or args.detail):
        raise ParameterError("--targets and --detail are for --picture field")

    mesh = load_mesh(args.mesh)
    for note in mesh.notes:
        _say(note)
    radius = _radius(args, mesh)
    if args.vertex is not None and not 0 <= args.vertex < mesh.n_vertices:
        raise ParameterError(
            f"--vertex must be a vertex index in 0..{mesh.n_vertices - 1}, got {args.vertex}"
        )
    result = None if args.picture == "locate" else _codes(mesh, args, radius).result
    what = ""
    if args.picture == "codes":
        ring = args.ring or args.rings
        if out is None:
            render.show_codes(
                mesh.vertices, mesh.faces, result, ring, mesh.colors, size=size,
                colormap=args.colormap, title=f"edgeLBP codes: {mesh.name}",
            )  # fmt: skip
            return 0
        picture = render.render_codes(
            mesh.vertices, mesh.faces, result, ring, size=size, shading=args.shading,
            legend=not args.no_legend, colormap=args.colormap,
        )  # fmt: skip
        what = (
            f"codes of ring {ring}, {result.n_admissible:,} of {mesh.n_vertices:,} vertices "
            "admissible"
        )
    elif args.picture == "locate":
        picture, what = _locate(mesh, args, radius, out, size)
        if picture is None:
            return 0
    elif args.picture == "rings":
        picture, what = _rings(mesh, args, radius, result, out, size)
        if picture is None:
            return 0
    else:
        picture, what = _field(mesh, args, radius, result, out, size)
        if picture is None:
            return 0
    picture.save(out, inputs=[args.mesh], force=args.force)
    print(f"wrote {out} ({picture.size[0]}x{picture.size[1]}): {what}, radius {radius:.4g}")
    return 0


def _rings(mesh, args, radius, result, out, size) -> tuple[Any, str]:
    from ..rings import Reason, ring_geometry
    from ..signals import compute_signal
    from . import render

    vertex = args.vertex
    if vertex is None:
        vertex = default_vertex(result, mesh.vertices, mesh.faces)
    if not result.admissible[vertex]:
        reason = Reason(int(result.reason[vertex])).name.lower().replace("_", " ")
        raise ParameterError(
            f"vertex {vertex} is not admissible ({reason}): choose another --vertex (or leave "
            "it out for one near the centre) or a smaller --radius"
        )
    h = compute_signal(
        args.signal, mesh.vertices, mesh.faces, colors=mesh.colors, quality=mesh.quality
    )
    geometry = ring_geometry(
        mesh.vertices, mesh.faces, h, vertex, radius, args.rings, args.samples,
        args.hole_tolerance,
    )  # fmt: skip
    if out is None:
        render.show_rings(mesh.vertices, mesh.faces, geometry, mesh.colors, size=size)
        return None, ""
    picture = render.render_rings(
        mesh.vertices, mesh.faces, geometry, mesh.colors, size=size, shading=args.shading
    )
    codes = " ".join(str(int(v)) for v in geometry.values)
    return picture, f"rings of vertex {vertex} (codes {codes})"


def _field(mesh, args, radius, result, out, size) -> tuple[Any, str]:
    from ..radius import parse_radius
    from ..rings import edge_lbp
    from ..signals import compute_signal
    from . import render

    n = mesh.n_vertices
    targets = args.targets or [max(4, int(round(f * n))) for f in DEFAULT_FRACTIONS]
    for t in targets:
        if not 4 <= t < n:
            raise ParameterError(
                f"--targets must be vertex counts in 4..{n - 1} (fewer than the mesh's {n:,}), "
                f"got {t}"
            )
    meshes = [(mesh.vertices, mesh.faces, mesh.colors)]
    results = [result]
    for t in targets:
        v, f, c = render.simplify(mesh.vertices, mesh.faces, mesh.colors, t)
        h = compute_signal(args.signal, v, f, colors=c, quality=None)
        results.append(edge_lbp(v, f, h, radius, args.rings, args.samples, args.hole_tolerance))
        meshes.append((v, f, c))
    centre = None if args.vertex is None else mesh.vertices[args.vertex]
    detail = None
    if args.detail is not None:
        detail = parse_radius(args.detail, "--detail").resolve(mesh.vertices)
    if out is None:
        render.show_field(meshes, results, size=size, detail=detail, centre=centre)
        return None, ""
    picture = render.render_field(
        meshes, results, size=size, shading=args.shading, detail=detail, centre=centre
    )
    counts = ", ".join(
        f"{info['n_vertices']:,} vertices: {info['n_arrows']:,} arrows" for info in picture.info
    )
    return picture, f"start-point field ({counts})"


def _locate(mesh, args, radius, out, size) -> tuple[Any, str]:
    from ..cli import _locate_query
    from ..locate import locate
    from ..radius import parse_radius
    from . import locate as pictures

    if args.radius is None and args.query.lower().endswith(".npz"):
        radius = None  # the descriptor's own
    query = _locate_query(args, radius)
    window = 3.0 * query.radius if args.window is None else args.window
    try:
        res = locate(
            mesh.vertices, mesh.faces, query, colors=mesh.colors, radius=radius,
            window=parse_radius(window, "window").resolve(mesh.vertices), signal=args.signal,
            rings=args.rings, samples=args.samples, quality=mesh.quality,
        )  # fmt: skip
    except ParameterError as exc:
        raise ParameterError(f"query {args.query}: {exc}") from None
    if out is None:
        pictures.show_locate(mesh.vertices, mesh.faces, res.distance, res.region, mesh.colors)
        return None, ""
    w = size[0] // (3 if mesh.colors is not None else 2)
    picture = pictures.render_locate(
        mesh.vertices, mesh.faces, res.distance, res.region, colors=mesh.colors,
        panel_size=(w, size[1] - pictures.CAPTION_HEIGHT), shading=args.shading,
    )  # fmt: skip
    what = (
        f"distance to {args.query} and region ({int(res.region.sum()):,} of {mesh.n_vertices:,}"
        f" vertices), window {res.window:.4g}"
    )
    return picture, what


def cli_command() -> Any:
    """The ``edgelbp view`` subcommand (a :class:`edgelbp.cli.Command`)."""
    from ..cli import Command

    return Command(
        "view",
        "show the codes of a mesh, the rings of a vertex or the start-point field in a window, "
        "or render them to a PNG (needs Open3D)",
        "edgelbp view mesh.ply --ring 5 --png codes.png\n"
        "  edgelbp view mesh.ply --picture rings --vertex 120 --png rings.png\n"
        "  edgelbp view mesh.ply --picture field --detail 10% --png field.png\n"
        "  edgelbp view vase.ply --picture locate --query sherd.ply --radius 2% --png where.png",
        _arguments,
        _run,
    )
