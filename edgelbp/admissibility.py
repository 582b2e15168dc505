"""Why vertices are not admissible, in words a user can act on.

SPEC's admissibility (edgelbp.rings.Reason) says per vertex why its rings do not count; these
turn the counts into advice: a mesh cut by unmerged duplicate vertices wants them merged, one
that is all boundary wants another surface, a radius too large for the mesh a smaller one.
Plain numpy on a :class:`edgelbp.mesh.Topology`, shared by the Python API and the file layer.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .errors import NoAdmissibleVertexError
from .mesh import mean_edge_length

__all__ = ["cut_text", "cut_vertices", "no_admissible_error", "reasons_text"]

#: Mean edge lengths between which the ring geometry holds in float64 (it does from 1e-77 to
#: 1e73 on the bone sample; fourth powers of coordinates leave float64's range past 1e+-77).
_SCALES = (1e-70, 1e70)


def cut_vertices(topo: Any) -> tuple[int, int]:
    """Boundary vertices lying exactly on another boundary vertex, and all boundary vertices.

    Two faces that meet at a position but not at a vertex are not joined: duplicated vertices
    (a triangle soup as STL-like exporters write it, a scan exported in pieces) cut the surface
    along them, and every ring that reaches the cut counts as touching a boundary.
    """
    edges = topo.edges[topo.boundary_edges]
    ends = np.unique(edges)
    if len(ends) == 0:
        return 0, 0
    _, inverse, count = np.unique(
        topo.vertices[ends], axis=0, return_inverse=True, return_counts=True
    )
    return int((count[inverse.ravel()] > 1).sum()), len(ends)


def cut_text(cut: int) -> str:
    return (
        f"{cut:,} boundary vertices lie exactly on another vertex, so the surface is cut "
        "there (unmerged duplicate vertices, or a triangle soup) and rings that reach the cut "
        "are not admissible: merge them first (PyMeshLab meshing_remove_duplicate_vertices, "
        "MeshLab Cleaning and Repairing > Remove Duplicate Vertices)"
    )


def no_admissible_error(
    label: str, topo: Any, counts: dict[str, int], radius: float, spec: str = ""
) -> NoAdmissibleVertexError:
    """The error for a mesh none of whose vertices is admissible, with what to do about it.

    The advice follows the cause: unmerged duplicate vertices (merge them), a surface that is
    all boundary (no radius helps), else a radius too large for the mesh (a smaller one).
    ``label`` (a file name) prefixes the message and ``spec`` (how the radius was given, e.g.
    "2% of the bounding-box diagonal") goes beside the radius; both may be empty.
    """
    n = topo.n_vertices
    problem = f"{label}: " if label else ""
    problem += f"no vertex of the {n:,}-vertex mesh is admissible at radius {radius:.4g} ("
    problem += f"{spec}; " if spec else ""
    problem += f"not admissible: {reasons_text(counts)})"
    cut, on_boundary = cut_vertices(topo)
    if cut:
        return NoAdmissibleVertexError(f"{problem}: {cut_text(cut)}")
    if on_boundary == int(topo.referenced.sum()):
        return NoAdmissibleVertexError(
            f"{problem}: every vertex of its faces lies on the mesh boundary (a single face or "
            "a strip), so no ring closes at any radius: pass a surface with interior vertices"
        )
    with np.errstate(over="ignore", under="ignore"):
        edge = mean_edge_length(topo.vertices, topo.faces)
    if not _SCALES[0] < edge < _SCALES[1]:  # every face degenerate: float64 gave out
        return NoAdmissibleVertexError(
            f"{problem}: its mean edge length is {edge:.3g}, a scale at which products of "
            "coordinates over- or underflow in double precision, so every face looks "
            "degenerate: rescale the mesh (e.g. to metres or millimetres)"
        )
    advice = (
        f"use a smaller radius, e.g. a few mean edge lengths ({3 * edge:.4g} is 3 mean edges)"
        if 3 * edge < radius
        else "the mesh has no interior at this scale: check that it is a closed or large "
        "enough surface"
    )
    return NoAdmissibleVertexError(
        f"{problem}: the radius is too large for the mesh or the mesh has no interior; {advice}"
    )


def reasons_text(counts: dict[str, int]) -> str:
    return ", ".join(
        f"{name.replace('_', ' ')} {count:,}"
        for name, count in counts.items()
        if name != "admissible"
    )
