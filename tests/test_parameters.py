"""One validator for the ring parameters: edge_lbp, ring_geometry and describe refuse alike."""

from __future__ import annotations

import numpy as np
import pytest

from edgelbp import describe, edge_lbp, ring_geometry, synthetic
from edgelbp.errors import ParameterError

V, F = synthetic.icosphere(1)
H = V[:, 2].copy()
GOOD = {"radius": 0.5, "rings": 2, "samples": 4, "hole_tolerance": 0.5}

BAD = [
    ({"radius": True}, "radius must be a positive finite length"),
    ({"radius": None}, "radius must be a positive finite length"),
    ({"radius": "1"}, "radius must be a positive finite length"),
    # the command line's share of the diagonal: the array API says how to pass it
    ({"radius": "4%"}, r"for 4% of the bounding-box diagonal pass 4 / 100 \* edgelbp\.radius"),
    ({"radius": float("inf")}, "radius must be a positive finite length"),
    ({"rings": None}, "rings must be an integer >= 1"),
    ({"rings": True}, "rings must be an integer >= 1"),
    ({"rings": 2.0}, "rings must be an integer >= 1"),
    ({"samples": None}, "samples must be an integer >= 3"),
    ({"samples": 2}, "samples must be an integer >= 3"),
    ({"samples": 40000}, "samples must be at most 32767"),
    ({"hole_tolerance": None}, r"hole_tolerance must be a fraction in \[0, 1\]"),
    ({"hole_tolerance": True}, r"hole_tolerance must be a fraction in \[0, 1\]"),
    ({"hole_tolerance": -0.1}, r"hole_tolerance must be a fraction in \[0, 1\]"),
]


@pytest.mark.parametrize(("bad", "match"), BAD)
def test_every_entry_point_refuses_alike(bad, match):
    p = {**GOOD, **bad}
    with pytest.raises(ParameterError, match=match):
        edge_lbp(V, F, H, p["radius"], p["rings"], p["samples"], p["hole_tolerance"])
    with pytest.raises(ParameterError, match=match):
        ring_geometry(V, F, H, 0, p["radius"], p["rings"], p["samples"], p["hole_tolerance"])
    with pytest.raises(ParameterError, match=match):
        describe(V, F, h=H, **p)


def test_good_values_accepted_everywhere():
    # numpy scalars are integers and floats too.
    p = {"radius": np.float32(0.5), "rings": np.int64(2), "samples": 4, "hole_tolerance": 0}
    res = edge_lbp(V, F, H, p["radius"], p["rings"], p["samples"], p["hole_tolerance"])
    assert res.values.shape == (len(V), 2) and res.samples == 4 and res.hole_tolerance == 0.0
    assert describe(V, F, h=H, **p).rings == 2
