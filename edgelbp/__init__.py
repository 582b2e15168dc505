"""edgeLBP: local binary patterns of colour and relief on triangle meshes.

The method of E. Moscoso Thompson and S. Biasotti, "Edge-based LBP description of surfaces with
colorimetric patterns" (EG 3DOR 2018). Arrays in, arrays out::

    import edgelbp
    res = edgelbp.edge_lbp(V, F, h, radius=0.05)             # per-vertex codes
    d = edgelbp.describe(V, F, colors=C, radius=0.05)        # per-mesh descriptor
    edgelbp.distance(d, other)                               # Bhattacharyya by default
    edgelbp.describe_collection(paths, client, radius="2%")    # many files: pool or Dask

PyMeshLab and Open3D stay at the edges: ``edgelbp.io`` (mesh files), ``edgelbp.plugin``
(PyMeshLab filters) and ``edgelbp.viz`` (pictures) import them only when used.
"""

from importlib.metadata import PackageNotFoundError
from importlib.metadata import version as _version

from . import errors
from .batch import describe_collection
from .descriptor import Descriptor, describe, histogram_matrix
from .distances import METRICS, distance, distance_matrix
from .locate import LocateResult, locate
from .mesh import Topology, mean_edge_length, topology, vertex_normals
from .rings import EdgeLBPResult, Reason, RingGeometry, edge_lbp, ring_geometry, ring_radii
from .signals import SIGNALS, compute_signal, gray, lightness, mean_curvature, shape_index

try:
    __version__ = _version("edgelbp")
except PackageNotFoundError:  # running from a source checkout
    __version__ = "0.1.0"

__all__ = [
    "METRICS",
    "SIGNALS",
    "Descriptor",
    "EdgeLBPResult",
    "LocateResult",
    "Reason",
    "RingGeometry",
    "Topology",
    "compute_signal",
    "describe",
    "describe_collection",
    "distance",
    "distance_matrix",
    "edge_lbp",
    "errors",
    "gray",
    "histogram_matrix",
    "lightness",
    "locate",
    "mean_curvature",
    "mean_edge_length",
    "ring_geometry",
    "ring_radii",
    "shape_index",
    "topology",
    "vertex_normals",
]
