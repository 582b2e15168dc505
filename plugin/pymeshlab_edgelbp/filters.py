"""The edgeLBP filters, written as PyMeshLab filters are: MeshSet methods with MeshLab names.

Each filter reads the arrays of the MeshSet's meshes, runs :mod:`edgelbp` and writes back
through PyMeshLab's own API, so the MeshSet stays the user's: the current mesh keeps its id,
name, colours, texture and every other attribute. A failure raises :class:`FilterError`, a
``pymeshlab.PyMeshLabException`` (as a failed PyMeshLab filter does) that is also an
:class:`edgelbp.errors.EdgeLBPError`.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import pymeshlab

from edgelbp._files import atomic_path, check_writable_folder
from edgelbp._progress import bar
from edgelbp.distances import check_metric, distance_matrix
from edgelbp.errors import EdgeLBPError
from edgelbp.io import NOT_ADMISSIBLE, MeshData, compute_codes
from edgelbp.radius import DEFAULT_RADIUS as _DEFAULT
from edgelbp.signals import CHANNEL_SIGNALS

__all__ = [
    "FilterError",
    "compute_scalar_by_edgelbp_per_vertex",
    "compute_color_by_edgelbp_per_vertex",
    "get_edgelbp_distance_matrix",
    "compute_scalar_by_edgelbp_pattern_distance_per_vertex",
    "save",
    "stored_parameters",
    "FILTERS",
]

#: Names of the per-vertex custom scalar attributes the per-vertex filter writes; with
#: ``signal='lab'`` each ring is written per channel, as ``edgelbp_L_ring<k>`` (a, b likewise).
RING_ATTRIBUTE = "edgelbp_ring{}"
_CODE_PREFIXES = ("", *(f"{c}_" for c in CHANNEL_SIGNALS["lab"]))
ADMISSIBLE_ATTRIBUTE = "edgelbp_admissible"
REASON_ATTRIBUTE = "edgelbp_reason"
#: Per-vertex attributes holding the parameters of the last computation (one value each), so
#: that the colour filter and :func:`save` know them.
PARAMETER_ATTRIBUTES = {
    "rings": "edgelbp_rings",
    "samples": "edgelbp_samples",
    "radius": "edgelbp_radius",
}
#: Default radius of the largest ring: edgelbp's one default (4% of the bounding-box diagonal,
#: :data:`edgelbp.radius.DEFAULT_RADIUS`).
DEFAULT_RADIUS = pymeshlab.PercentageValue(_DEFAULT.value)


#: tqdm's ``disable`` for the filters' progress bars over the vertices: None shows them on
#: stderr when it is a terminal (a 655K-vertex mesh takes minutes), and nothing otherwise, so
#: that scripts' logs stay clean; False always shows them, True never.
PROGRESS_DISABLE: bool | None = None


def _progress(label: str | None = None) -> Any:
    """The filters' bar maker (``PROGRESS_DISABLE``); with ``label``, compute_codes' bar for
    the mesh ``label``, kept when done."""
    disable = PROGRESS_DISABLE

    def make(iterable: Any = None, **kwargs: Any) -> Any:
        if label is not None:
            kwargs.update(desc=f"edgeLBP {label}", leave=True)
        return bar(iterable, disable=disable, **kwargs)

    return make


class FilterError(pymeshlab.PyMeshLabException, EdgeLBPError):
    """An edgeLBP filter failed; the message says why and what to do."""


def _fail(filter_name: str, exc: Exception) -> FilterError:
    # The two-line form of PyMeshLab's own "Failed to apply filter" messages.
    return FilterError(f"Failed to apply filter: {filter_name}\nDetails: {exc}")


def _check_ring(ring: Any, rings: Any) -> None:
    """The ring shown as quality: an integer in 1..rings, or -1 for the largest (rings not yet
    validated is left to the codes' own check)."""
    if isinstance(ring, bool) or not isinstance(ring, (int, np.integer)):
        raise EdgeLBPError(f"ring must be an integer, got {ring!r}")
    if isinstance(rings, (int, np.integer)) and ring != -1 and not 1 <= ring <= rings:
        raise EdgeLBPError(f"ring must lie in 1..{rings} (or be -1, the largest), got {ring}")


def _mesh_data(mesh: Any, name: str) -> MeshData:
    if mesh.vertex_number() == 0:
        raise EdgeLBPError(f"mesh {name!r} is empty: load a mesh with faces first")
    if mesh.face_number() == 0:
        raise EdgeLBPError(
            f"mesh {name!r} is a point cloud: edgeLBP needs faces; reconstruct a surface first "
            "(e.g. generate_surface_reconstruction_screened_poisson)"
        )
    if not mesh.is_compact():
        raise EdgeLBPError(
            f"mesh {name!r} has deleted elements: call its compact() method (or save and "
            "reload it) first"
        )
    colors = np.array(mesh.vertex_color_matrix()) if mesh.has_vertex_color() else None
    notes = ()
    if colors is None and "dummy.png" in mesh.textures():  # MeshLab's stand-in for a missing image
        notes = (
            "its texture image was not found when it was loaded (MeshLab substituted "
            "dummy.png): put the image beside the mesh file and load it again",
        )
    elif colors is None and mesh.texture_number() > 0:
        notes = ("the mesh is textured: run compute_color_from_texture_per_vertex() first",)
    return MeshData(
        vertices=np.array(mesh.vertex_matrix(), dtype=np.float64),
        faces=np.array(mesh.face_matrix(), dtype=np.int64),
        colors=colors,
        quality=np.array(mesh.vertex_scalar_array()) if mesh.has_vertex_scalar() else None,
        name=name,
        notes=notes,
    )


def _has_attribute(mesh: Any, name: str) -> bool:
    try:
        mesh.vertex_custom_scalar_attribute_array(name)
    except pymeshlab.PyMeshLabException:
        return False
    return True


def _transfer(ms: Any, mesh: Any, values: np.ndarray | None, rgba: np.ndarray | None) -> None:
    """Put per-vertex values into the quality (or colours into the colours) of ``mesh``.

    PyMeshLab can add a custom attribute from Python but never overwrite one (nor remove it),
    so new values reach an existing mesh through a temporary point cloud at the same vertex
    positions and MeshLab's *Vertex Attribute Transfer* from its nearest vertex (exact: each
    vertex finds its own copy at distance 0). Vertices that share a position cannot be told
    apart this way, so the result is checked and :class:`EdgeLBPError` raised when it differs.
    """
    kwargs: dict[str, Any] = {"vertex_matrix": np.array(mesh.vertex_matrix())}
    if values is not None:
        kwargs["v_scalar_array"] = np.ascontiguousarray(values, dtype=np.float64)
    if rgba is not None:
        kwargs["v_color_matrix"] = np.ascontiguousarray(rgba, dtype=np.float64)
    target = mesh.id()
    ms.add_mesh(pymeshlab.Mesh(**kwargs), "edgelbp_transfer", set_as_current=False)
    source = max(m.id() for m in ms)
    try:
        ms.transfer_attributes_per_vertex(
            sourcemesh=source,
            targetmesh=target,
            vertexsampling=True,
            colortransfer=rgba is not None,
            qualitytransfer=values is not None,
        )
    finally:
        ms.set_current_mesh(source)
        ms.delete_current_mesh()
        ms.set_current_mesh(target)
    mesh = ms.current_mesh()
    got = mesh.vertex_scalar_array() if values is not None else None
    if got is not None and not np.array_equal(got, values):
        raise EdgeLBPError(
            f"mesh {mesh.label()!r} has vertices at the same position with different codes, "
            "which PyMeshLab cannot store apart: merge them first "
            "(meshing_remove_duplicate_vertices)"
        )


def _set_attributes(ms: Any, mesh: Any, columns: dict[str, np.ndarray]) -> None:
    """Create or replace per-vertex custom scalar attributes of the current mesh.

    A new name is added directly; an existing one is replaced through the quality (see
    :func:`_transfer`), so running a filter again leaves the same attributes, not more. The
    quality is overwritten on the way: callers set it last.
    """
    for name, values in columns.items():
        values = np.ascontiguousarray(values, dtype=np.float64)
        if not _has_attribute(mesh, name):
            mesh.add_vertex_custom_scalar_attribute(values, name)
            continue
        _transfer(ms, mesh, values, None)
        mesh = ms.current_mesh()
        ms.compute_new_custom_scalar_attribute_per_vertex(name=name, expr="q")


def _set_constants(ms: Any, constants: dict[str, float]) -> None:
    """Per-vertex attributes holding one number each (the parameters the codes were made with)."""
    for name, value in constants.items():
        ms.compute_new_custom_scalar_attribute_per_vertex(name=name, expr=repr(float(value)))


def stored_parameters(mesh: Any) -> dict[str, float] | None:
    """The rings, samples and radius the codes of ``mesh`` were computed with (None: no codes)."""
    if not all(_has_attribute(mesh, name) for name in PARAMETER_ATTRIBUTES.values()):
        return None
    return {
        key: float(mesh.vertex_custom_scalar_attribute_array(name)[0])
        for key, name in PARAMETER_ATTRIBUTES.items()
    }


def compute_scalar_by_edgelbp_per_vertex(
    self: pymeshlab.MeshSet,
    radius: pymeshlab.PercentageValue | pymeshlab.PureValue | float = DEFAULT_RADIUS,
    rings: int = 5,
    samples: int = 15,
    signal: str = "lightness",
    ring: int = -1,
    holetolerance: float = 0.5,
    codes: str = "sum",
    pool: str = "auto",
) -> dict[str, Any]:
    """edgeLBP per vertex: the local binary pattern of colour or relief around each vertex.

    Computes the edgeLBP code of every vertex of the current mesh (Moscoso Thompson and
    Biasotti, 3DOR 2018): ``rings`` concentric rings where spheres of radius
    k * radius / rings about the vertex cut the surface, ``samples`` equidistant points on each
    ring, and the number of them whose signal exceeds the vertex's. The code of ring ``ring``
    is stored in the vertex **quality** (so *compute_color_from_scalar_per_vertex* colours it
    and *save_current_mesh(..., save_vertex_quality=True)* saves it); every ring is stored in
    the custom scalar attribute ``edgelbp_ring<k>``, admissibility in ``edgelbp_admissible``
    (1/0) and the reason a vertex is not admissible in ``edgelbp_reason`` (0 admissible,
    1 boundary, 2 multiply connected, 3 non-manifold, 4 degenerate, 5 unreferenced). Vertices
    that are not admissible get -1. The parameters go with the codes, one value per vertex, in
    ``edgelbp_rings``, ``edgelbp_samples`` and ``edgelbp_radius`` (absolute), for
    *compute_color_by_edgelbp_per_vertex* and for :func:`save`. Running it again replaces
    these attributes. The mesh is changed in place: it keeps its id, name, colours and texture.

    Parameters
    ----------
    radius : PercentageValue | PureValue | float = 4%
        *Radius*: radius of the largest ring, as a percentage of the bounding-box diagonal or
        as an absolute length (a float or PureValue) in model units. The default, 4%, is
        edgelbp's everywhere (docs/method.md says why); 0.4 of the pattern's period is best
        when the period is known.
    rings : int = 5
        *Rings*: number of concentric rings.
    samples : int = 15
        *Samples*: points per ring; codes lie in 0..samples.
    signal : str = 'lightness'
        *Signal*: the per-vertex scalar the pattern lives in: 'lightness' (CIELab L* of the
        vertex colour), 'gray', 'quality' (the current vertex quality), 'mean_curvature',
        'shape_index' or 'relief' (relief patterns; 'relief' is the height over the surface
        smoothed at the ring's scale, ``edgelbp.signals.relief``), or 'lab' (CIELab L*, a* and
        b*: three channels, for patterns that differ in hue; the codes go into
        ``edgelbp_L_ring<k>``, ``edgelbp_a_ring<k>`` and ``edgelbp_b_ring<k>``, and the quality
        gets L*'s).
    ring : int = -1
        *Ring in quality*: which ring's code (1..rings) goes into the vertex quality; -1 means
        the largest.
    holetolerance : float = 0.5
        *Hole tolerance*: a second loop of a ring at least this fraction as long as the ring
        makes the vertex multiply connected (not admissible); 0 rejects any second loop.
    codes : str = 'sum'
        *Codes*: how the descriptor bins a ring: 'sum' (the paper's count of the samples above
        the vertex, samples + 1 bins) or 'riu2' (that count for uniform rings, at most 2
        transitions, and one bin for all others: samples + 2 bins). The per-vertex codes are
        the counts either way.
    pool : str = 'auto'
        *Pool*: which vertices the descriptor counts: 'all' admissible vertices, or 'quiet'
        (those where the signal is quietest over twice the radius,
        ``edgelbp.signals.quiet_vertices``: keeps a shape's own detail out of a relief
        descriptor); 'auto': 'quiet' for the 'relief' signal, 'all' otherwise. The per-vertex
        codes are every vertex's either way.

    Returns
    -------
    dict
        ``descriptor`` (rings x (samples + 1) ndarray, each row the histogram of one ring's
        codes over the admissible vertices of the pool), ``n_admissible`` (those the descriptor
        counts), ``n_vertices``, ``not_admissible`` (dict of reason to vertex count), and the
        parameters: ``radius`` (absolute), ``radius_given``, ``rings``, ``samples``,
        ``signal``, ``ring``, ``holetolerance``, ``codes``, ``pool``; ``warnings``: one line
        per defect of the mesh that made vertices not admissible (several components,
        non-manifold edges, unmerged duplicate vertices).

    Notes
    -----
    The attributes and quality are written with MeshLab's own filters (*Define New Per Vertex
    Attribute*, *Per Vertex Quality Function* and, to replace an attribute of an earlier run,
    *Vertex Attribute Transfer* from a temporary point cloud), which therefore appear in the
    MeshSet's filter script. Save with :func:`save` (``edgelbp.plugin.save``) to keep them.
    """
    name = "compute_scalar_by_edgelbp_per_vertex"
    try:
        if self.mesh_number() == 0:
            raise EdgeLBPError("the MeshSet is empty: load a mesh first (load_new_mesh)")
        mesh = self.current_mesh()
        data = _mesh_data(mesh, mesh.label())
        _check_ring(ring, rings)  # before the codes, which take minutes on a large mesh
        codes = compute_codes(
            data,
            radius=radius,
            rings=rings,
            samples=samples,
            signal=signal,
            hole_tolerance=holetolerance,
            codes=codes,
            pool=pool,
            progress=_progress(mesh.label()),
        )
        chosen = codes.descriptor.rings if ring == -1 else int(ring)
    except EdgeLBPError as exc:
        raise _fail(name, exc) from None
    result = codes.result
    values = np.asarray(result.values)
    labels = codes.descriptor.row_labels
    columns = {f"edgelbp_{label}": values[:, k] for k, label in enumerate(labels)}
    columns[ADMISSIBLE_ATTRIBUTE] = result.admissible
    columns[REASON_ATTRIBUTE] = result.reason
    try:
        _set_attributes(self, mesh, columns)
    except EdgeLBPError as exc:
        raise _fail(name, exc) from None
    mesh = self.current_mesh()  # the MeshSet has held (and dropped) a temporary mesh since
    for stale in _code_attributes(mesh):  # rings or channels of an earlier run
        if stale not in columns:
            self.compute_new_custom_scalar_attribute_per_vertex(
                name=stale, expr=str(NOT_ADMISSIBLE)
            )
    _set_constants(
        self,
        {
            PARAMETER_ATTRIBUTES["rings"]: codes.descriptor.rings,
            PARAMETER_ATTRIBUTES["samples"]: codes.descriptor.samples,
            PARAMETER_ATTRIBUTES["radius"]: codes.radius,
        },
    )
    self.compute_scalar_by_function_per_vertex(q=f"edgelbp_{labels[chosen - 1]}")
    return {
        "descriptor": np.array(codes.descriptor.matrix),
        "n_admissible": codes.descriptor.n_admissible,
        "n_vertices": codes.descriptor.n_vertices,
        "not_admissible": {k: v for k, v in result.reason_counts().items() if k != "admissible"},
        "radius": codes.radius,
        "radius_given": codes.radius_given,
        "rings": codes.descriptor.rings,
        "samples": codes.descriptor.samples,
        "signal": codes.descriptor.signal,
        "ring": chosen,
        "holetolerance": codes.descriptor.hole_tolerance,
        "codes": codes.descriptor.mapping,
        "pool": codes.descriptor.pool,
        "warnings": list(codes.warnings),
    }


def get_edgelbp_distance_matrix(
    self: pymeshlab.MeshSet,
    radius: pymeshlab.PercentageValue | pymeshlab.PureValue | float = DEFAULT_RADIUS,
    rings: int = 5,
    samples: int = 15,
    signal: str = "lightness",
    metric: str = "bhattacharyya",
    holetolerance: float = 0.5,
    codes: str = "sum",
    scales: int = 1,
    pool: str = "auto",
) -> dict[str, Any]:
    """edgeLBP distances: compare the patterns of every visible mesh of the MeshSet.

    Describes every visible mesh with the edgeLBP descriptor (one histogram of codes per
    ring) and returns the matrix of distances between them: the retrieval of similar
    patterns inside one MeshLab project. The meshes are not changed.

    Parameters
    ----------
    radius : PercentageValue | PureValue | float = 4%
        *Radius*: radius of the largest ring; a percentage is taken of each mesh's own
        bounding-box diagonal, an absolute length (float or PureValue) is the same for all.
    rings : int = 5
        *Rings*: number of concentric rings.
    samples : int = 15
        *Samples*: points per ring.
    signal : str = 'lightness'
        *Signal*: 'lightness', 'gray', 'quality', 'mean_curvature', 'shape_index', 'relief' or
        'lab' (L*, a*, b*: three channels, compared channel by channel, each weighing the same).
    metric : str = 'bhattacharyya'
        *Distance*: 'bhattacharyya' (the paper's), 'euclidean' or 'emd'.
    holetolerance : float = 0.5
        *Hole tolerance*: see *compute_scalar_by_edgelbp_per_vertex*.
    codes : str = 'sum'
        *Codes*: 'sum' (the paper's) or 'riu2' (uniform patterns, one bin for the others); see
        *compute_scalar_by_edgelbp_per_vertex*.
    scales : int = 1
        *Scales*: number of radii of a multi-scale descriptor, radius x s / scales for
        s = 1..scales (2: the radius and half of it), their histograms stacked.
    pool : str = 'auto'
        *Pool*: which vertices each descriptor counts; see
        *compute_scalar_by_edgelbp_per_vertex* ('auto': 'quiet' for 'relief', else 'all').

    Returns
    -------
    dict
        ``distance_matrix`` (N x N ndarray, in the order of ``mesh_ids``), ``mesh_ids``
        (list of int), ``mesh_names`` (list of str), ``descriptors`` (N x rings x
        (samples + 1) ndarray), ``n_admissible`` (list of int), ``radius`` (list of the
        absolute radii), and the parameters ``rings``, ``samples``, ``signal``, ``metric``,
        ``codes``, ``scales``, ``pool``.
    """
    name = "get_edgelbp_distance_matrix"
    try:
        radii = _scaled_radii(radius, scales)
        check_metric(metric)  # before describing every mesh
    except EdgeLBPError as exc:
        raise _fail(name, exc) from None
    ids: list[int] = []
    names: list[str] = []
    found = []
    try:
        for mesh in self:
            if not mesh.is_visible():
                continue
            label = mesh.label()
            found.append(
                compute_codes(
                    _mesh_data(mesh, label),
                    radius=radii,
                    rings=rings,
                    samples=samples,
                    signal=signal,
                    hole_tolerance=holetolerance,
                    codes=codes,
                    pool=pool,
                    progress=_progress(label),
                )
            )
            ids.append(mesh.id())
            names.append(label)
        if not found:
            raise EdgeLBPError(
                "the MeshSet has no visible mesh: load meshes (or make them visible) first"
            )
        descriptors = [c.descriptor for c in found]
        distances = distance_matrix(descriptors, metric=metric)
    except EdgeLBPError as exc:
        raise _fail(name, exc) from None
    return {
        "distance_matrix": distances,
        "mesh_ids": ids,
        "mesh_names": names,
        "descriptors": np.stack([d.matrix for d in descriptors]),
        "n_admissible": [d.n_admissible for d in descriptors],
        "radius": [c.radius for c in found],
        "rings": descriptors[0].rings,
        "samples": descriptors[0].samples,
        "signal": descriptors[0].signal,
        "metric": metric,
        "codes": descriptors[0].mapping,
        "scales": len(radii),
        "pool": descriptors[0].pool,
    }


def _scaled_radii(radius: Any, scales: Any) -> list[Any]:
    """``scales`` radii radius x s / scales, s = 1..scales, each relative when ``radius`` is."""
    from edgelbp.radius import Radius, parse_radius

    if isinstance(scales, bool) or not isinstance(scales, (int, np.integer)) or scales < 1:
        raise EdgeLBPError(f"scales must be an integer >= 1, got {scales!r}: 1 is one radius")
    spec = parse_radius(radius)
    return [Radius(spec.value * s / scales, spec.relative) for s in range(1, int(scales) + 1)]


def compute_color_by_edgelbp_per_vertex(
    self: pymeshlab.MeshSet,
    ring: int = -1,
    samples: int = -1,
    colormap: str = "viridis",
) -> dict[str, Any]:
    """Colour by edgeLBP: vertex colours from the codes of one ring.

    For MeshLab users who only want to look: the codes that
    ``compute_scalar_by_edgelbp_per_vertex`` stored in the ``edgelbp_ring<k>`` attributes become
    the vertex colours, with the colormap of edgelbp's pictures (grey where a vertex is not
    admissible). The ring count and P of the last computation are read from the mesh (the
    ``edgelbp_rings`` and ``edgelbp_samples`` attributes the codes filter stores with them).
    After a ``signal='lab'`` run the L* codes (``edgelbp_L_ring<k>``) are shown.
    The mesh's own colours are replaced, so run it on a copy if you need them.

    Parameters
    ----------
    ring : int = -1
        Ring whose codes colour the mesh (1..rings of the last computation); -1 is the largest.
    samples : int = -1
        P of the codes (they lie in 0..P); -1 reads it from the mesh. Another value than the
        one the codes were computed with is refused.
    colormap : str = 'viridis'
        A perceptual matplotlib colormap: viridis, cividis, plasma, inferno or magma.

    Returns
    -------
    dict
        ``ring`` (the ring used), ``samples`` (P) and ``colored`` (vertices with a code).
    """
    from edgelbp.viz.colors import code_colors

    name = "compute_color_by_edgelbp_per_vertex"
    try:
        if self.mesh_number() == 0:
            raise EdgeLBPError("the MeshSet is empty: load a mesh first (load_new_mesh)")
        mesh = self.current_mesh()
        stored = stored_parameters(mesh)
        if stored is None:
            raise EdgeLBPError(
                "the current mesh has no edgeLBP codes: run "
                "compute_scalar_by_edgelbp_per_vertex() first"
            )
        rings, computed_p = int(stored["rings"]), int(stored["samples"])
        k = rings if ring == -1 else int(ring)
        if not 1 <= k <= rings:
            raise EdgeLBPError(
                f"ring must be -1 or lie in 1..{rings} (the codes have {rings} rings), got {ring}"
            )
        if samples not in (-1, computed_p):
            raise EdgeLBPError(
                f"the codes were computed with samples={computed_p}, got samples={samples}: "
                "leave samples=-1 (read from the mesh)"
            )
        # The one-channel codes, or L*'s after a lab run (the other set then holds only -1).
        candidates = [f"edgelbp_{prefix}ring{k}" for prefix in _CODE_PREFIXES]
        found = [
            np.rint(mesh.vertex_custom_scalar_attribute_array(c))
            for c in candidates
            if _has_attribute(mesh, c)
        ]
        if not found:
            raise EdgeLBPError(
                f"the current mesh has no codes of ring {k}: run "
                "compute_scalar_by_edgelbp_per_vertex() again"
            )
        values = next((v for v in found if (v >= 0).any()), found[0])
        rgb = code_colors(values.astype(np.int64), computed_p, colormap)
        _transfer(self, mesh, None, np.column_stack([rgb, np.ones(len(rgb))]))
    except (EdgeLBPError, ValueError) as exc:
        raise _fail(name, exc) from None
    return {"ring": k, "samples": computed_p, "colored": int((values >= 0).sum())}


def _code_attributes(mesh: Any) -> list[str]:
    """The ``edgelbp_ring<k>`` attributes of ``mesh``, then each channel's (``edgelbp_L_ring1``)."""
    names = []
    for prefix in _CODE_PREFIXES:
        k = 1
        while _has_attribute(mesh, f"edgelbp_{prefix}ring{k}"):
            names.append(f"edgelbp_{prefix}ring{k}")
            k += 1
    return names


def edgelbp_attribute_names(mesh: Any) -> list[str]:
    """Names of the edgeLBP per-vertex attributes ``mesh`` holds, rings first."""
    extra = [ADMISSIBLE_ATTRIBUTE, REASON_ATTRIBUTE, *PARAMETER_ATTRIBUTES.values()]
    return _code_attributes(mesh) + [n for n in extra if _has_attribute(mesh, n)]


def save(ms: pymeshlab.MeshSet, path: str | os.PathLike[str], **kwargs: Any) -> Path:
    """Save the current mesh with every edgeLBP attribute: ``save_current_mesh`` that keeps them.

    PyMeshLab's writer drops custom attributes unless each is named in a ``__ca_vs__<name>``
    flag; this passes one for every ``edgelbp_*`` attribute of the mesh (the rings,
    admissibility, reason and the parameters), and the vertex quality. Read the file back with
    :func:`edgelbp.io.load_codes` (arrays, or attributes of a MeshSet again). MeshLab shows the
    quality; Open3D's ``open3d.t.io.read_point_cloud`` and ``plyfile`` read every property.

    Parameters
    ----------
    ms : pymeshlab.MeshSet
    path : str or path-like
        A ``.ply`` (the format that stores custom attributes); its folder must exist.
    **kwargs
        More ``save_current_mesh`` options (e.g. ``binary=False``).

    Returns
    -------
    pathlib.Path

    Raises
    ------
    FilterError
        An empty MeshSet, a mesh without edgeLBP codes, or a path that is not a ``.ply``.
    """
    from edgelbp.io import keep_working_directory

    out = Path(path)
    try:
        if ms.mesh_number() == 0:
            raise EdgeLBPError("the MeshSet is empty: load a mesh first (load_new_mesh)")
        names = edgelbp_attribute_names(ms.current_mesh())
        if not names:
            raise EdgeLBPError(
                "the current mesh has no edgeLBP codes: run "
                "compute_scalar_by_edgelbp_per_vertex() first"
            )
        if out.suffix.lower() != ".ply":
            raise EdgeLBPError(
                f"{out} must be a .ply: it is the format that keeps custom attributes"
            )
        if not out.resolve().parent.is_dir():
            raise EdgeLBPError(f"the folder {out.parent} does not exist: create it first")
        if out.is_dir():
            raise EdgeLBPError(f"{out} is a folder: give a file name inside it")
        why = check_writable_folder(out.resolve())
        if why is not None:
            raise EdgeLBPError(
                f"cannot write in {out.parent} ({why}): choose another folder or make it writable"
            )
    except EdgeLBPError as exc:
        raise _fail("save", exc) from None
    flags = {f"__ca_vs__{name}": True for name in names}
    options = {"save_vertex_quality": ms.current_mesh().has_vertex_scalar(), **flags, **kwargs}
    # Atomically: PyMeshLab writes a temporary .ply beside the output, renamed over it only
    # once complete, so a failed or interrupted save never leaves half a file.
    with atomic_path(out.resolve(), ".ply") as tmp, keep_working_directory():
        ms.save_current_mesh(str(tmp), **options)
    return out


#: Per-vertex custom scalar attributes of the localisation filter.
DISTANCE_ATTRIBUTE = "edgelbp_pattern_distance"
REGION_ATTRIBUTE = "edgelbp_pattern_region"
#: Default window of the localisation filter: 15% of the bounding-box diagonal, 3.75 times the
#: default radius (4%), the held-out choice of scripts/run_localisation_experiment.py.
DEFAULT_WINDOW = pymeshlab.PercentageValue(15.0)


def _query_descriptor(ms: Any, query: Any, radius: Any, rings, samples, signal, tol) -> Any:
    """A Descriptor from a Descriptor, a descriptor .npz path, or a mesh id of the MeshSet."""
    from pathlib import Path

    from edgelbp.descriptor import Descriptor

    if isinstance(query, Descriptor):
        return query
    if isinstance(query, (int, np.integer)) and not isinstance(query, bool):
        ids = [m.id() for m in ms]
        if int(query) not in ids:
            raise EdgeLBPError(f"query mesh id {query} is not in the MeshSet (ids: {ids})")
        mesh = ms.mesh(int(query))
        data = _mesh_data(mesh, mesh.label())
        return compute_codes(
            data, radius=radius, rings=rings, samples=samples, signal=signal, hole_tolerance=tol,
            progress=_progress(mesh.label()),
        ).descriptor  # fmt: skip
    if isinstance(query, (str, Path)):
        if not Path(query).is_file():  # Descriptor.load's FileNotFoundError is no FilterError
            problem = "is not a file" if Path(query).exists() else "does not exist"
            raise EdgeLBPError(
                f"query {query} {problem}: pass a descriptor .npz (Descriptor.save, edgelbp "
                "describe), or load the sample mesh (load_new_mesh) and pass its id"
            )
        return Descriptor.load(query)
    raise EdgeLBPError(
        f"query must be a Descriptor, a descriptor .npz path or a mesh id, got {query!r}"
    )


def compute_scalar_by_edgelbp_pattern_distance_per_vertex(
    self: pymeshlab.MeshSet,
    query: Any = -1,
    window: pymeshlab.PercentageValue | pymeshlab.PureValue | float = DEFAULT_WINDOW,
    radius: pymeshlab.PercentageValue | pymeshlab.PureValue | float = DEFAULT_RADIUS,
    rings: int = 5,
    samples: int = 15,
    signal: str = "lightness",
    metric: str = "bhattacharyya",
    rule: str = "cut",
    threshold: float = -1.0,
    holetolerance: float = 0.5,
) -> dict[str, Any]:
    """edgeLBP pattern distance: where on the current mesh the pattern of a query is.

    For every vertex of the current mesh, the edgeLBP codes (see
    *compute_scalar_by_edgelbp_per_vertex*) of the vertices within ``window`` of it, on the
    connected piece of surface about it, are pooled into a descriptor and compared with the
    query's (:func:`edgelbp.locate`). The distance is stored in the vertex **quality** and in
    the custom scalar attribute ``edgelbp_pattern_distance`` (-1 where the window has too few
    admissible vertices); the vertices judged to carry the pattern (by ``rule``, or distance
    at most ``threshold``) get 1 in ``edgelbp_pattern_region``, the others 0. The mesh keeps
    its id, name and colours.

    Parameters
    ----------
    query : int | str | Descriptor = -1
        *Query*: the pattern sought: the id of another mesh of the MeshSet (a sample or a
        hand-cut fragment, described here with the same parameters, at the radius and half
        of it), a descriptor ``.npz``
        file (``Descriptor.save``, ``edgelbp describe``) or a Descriptor.
    window : PercentageValue | PureValue | float = 15%
        *Window*: radius of each vertex's window, a percentage of the current mesh's
        bounding-box diagonal or a length; 2.5-4 times the radius (3.75 by default).
    radius : PercentageValue | PureValue | float = 4%
        *Radius*: radius of the largest ring, of the current mesh's bounding-box diagonal; a
        file or Descriptor query must have been described at the same absolute radius.
    rings : int = 5
        *Rings*: number of concentric rings (the query's).
    samples : int = 15
        *Samples*: points per ring (the query's).
    signal : str = 'lightness'
        *Signal*: as in *compute_scalar_by_edgelbp_per_vertex* (the query's).
    metric : str = 'bhattacharyya'
        *Distance*: 'bhattacharyya', 'euclidean' or 'emd'.
    rule : str = 'cut'
        *Region rule*: 'cut', each vertex's own evidence (codes and tones) labelled by a
        minimum graph cut over the mesh edges, from the 'background' region; 'background', the
        windows nearer the query than a background model of the mesh, averaged over the
        window, with the tones learned on the mesh (:func:`edgelbp.locate`); 'otsu', Otsu's
        threshold of the distances.
    threshold : float = -1
        *Threshold*: a fixed distance at or below which a vertex is in the region; -1 uses
        ``rule``.
    holetolerance : float = 0.5
        *Hole tolerance*: for a mesh-id query (a file or Descriptor query brings its own).

    Returns
    -------
    dict
        ``threshold``, ``threshold_rule`` ('background', 'otsu', 'cut' or 'fixed'), ``n_region``,
        ``n_vertices``, ``n_undefined`` (vertices without a distance), ``distance_range`` (min,
        max of the defined distances), and the parameters ``radius`` and ``window`` (absolute),
        ``rings``, ``samples``, ``signal``, ``metric``, ``min_vertices``, ``query``.
    """
    from edgelbp.locate import check_signal, locate, query_radii
    from edgelbp.radius import parse_radius

    name = "compute_scalar_by_edgelbp_pattern_distance_per_vertex"
    try:
        check_signal(signal)  # before the query is described with it
        if self.mesh_number() == 0:
            raise EdgeLBPError("the MeshSet is empty: load a mesh first (load_new_mesh)")
        if isinstance(query, (int, np.integer)) and query == -1:
            raise EdgeLBPError(
                "pass query=: the id of a sample mesh of the MeshSet, or a descriptor .npz"
            )
        mesh = self.current_mesh()
        data = _mesh_data(mesh, mesh.label())
        absolute = parse_radius(radius).resolve(data.vertices)
        radii = query_radii(absolute)  # a mesh query: described at R/2 and R
        q = _query_descriptor(self, query, radii, rings, samples, signal, holetolerance)
        result = locate(
            data.vertices,
            data.faces,
            q,
            colors=data.colors,
            radius=absolute,
            window=parse_radius(window, "window").resolve(data.vertices),
            signal=signal,
            rings=rings,
            samples=samples,
            metric=metric,
            rule=rule,
            threshold=None if threshold == -1 else float(threshold),
            quality=data.quality,
            progress=_progress(),
        )
    except EdgeLBPError as exc:
        raise _fail(name, exc) from None
    distance = np.nan_to_num(result.distance, nan=-1.0)
    try:
        _set_attributes(self, mesh, {DISTANCE_ATTRIBUTE: distance, REGION_ATTRIBUTE: result.region})
    except EdgeLBPError as exc:
        raise _fail(name, exc) from None
    self.compute_scalar_by_function_per_vertex(q=DISTANCE_ATTRIBUTE)
    defined = result.distance[np.isfinite(result.distance)]
    return {
        "threshold": result.threshold,
        "threshold_rule": result.threshold_rule,
        "n_region": int(result.region.sum()),
        "n_vertices": data.n_vertices,
        "n_undefined": int(data.n_vertices - defined.size),
        "distance_range": (float(defined.min()), float(defined.max())) if defined.size else None,
        "radius": result.radius,
        "window": result.window,
        "rings": result.rings,
        "samples": result.samples,
        "signal": result.signal,
        "metric": result.metric,
        "min_vertices": result.min_vertices,
        "query": result.query,
    }


#: The plugin's filters, by name.
FILTERS = {
    f.__name__: f
    for f in (
        compute_scalar_by_edgelbp_per_vertex,
        compute_color_by_edgelbp_per_vertex,
        get_edgelbp_distance_matrix,
        compute_scalar_by_edgelbp_pattern_distance_per_vertex,
    )
}
