"""The paper's baselines: colour histograms (Hist1, Hist2) and meshLBP (Werghi et al. 2015)."""

from .histograms import hist1, hist2, lightness_histogram
from .meshlbp import MeshLBPResult, describe_meshlbp, mesh_lbp, ordered_rings

__all__ = [
    "hist1",
    "hist2",
    "lightness_histogram",
    "MeshLBPResult",
    "mesh_lbp",
    "ordered_rings",
    "describe_meshlbp",
]
