"""The pattern dataset generator (scripts/make_pattern_dataset.py), on its tiny size."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from edgelbp.io import load_mesh
from edgelbp.mesh import topology

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "make_pattern_dataset.py"


@pytest.fixture(scope="module")
def gen():
    spec = importlib.util.spec_from_file_location("make_pattern_dataset", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def tiny(gen, tmp_path_factory):
    out = tmp_path_factory.mktemp("tiny")
    meta = gen.make_dataset(out, size="tiny", seed=3, progress=False)
    return out, meta


def test_tiny_dataset_layout(tiny):
    out, meta = tiny
    lines = (out / "labels.csv").read_text().splitlines()
    assert lines[0] == "name,class"
    rows = [line.split(",") for line in lines[1:]]
    assert len(rows) == 4
    assert {c for _, c in rows} == {"stripes", "dots"}
    assert {n for n, _ in rows} == {"stripes__bone", "dots__bone", "stripes__cup", "dots__cup"}
    saved = json.loads((out / "meta.json").read_text())
    assert saved == json.loads(json.dumps(meta))
    assert saved["period"] == 0.1 and saved["target_vertices"] == 2000
    for item in saved["models"]:
        assert 0.85 <= item["coverage"] <= 1.0 + 1e-9
        assert item["background"] in ("black", "white")
        assert 1700 <= item["n_vertices"] <= 2300


def test_models_are_closed_black_and_white_at_their_area(tiny):
    out, meta = tiny
    for item in meta["models"]:
        mesh = load_mesh(out / item["file"])
        assert mesh.color_source == "vertex"
        assert set(np.unique(mesh.colors[:, :3])) <= {0.0, 1.0}
        # Grey: R = G = B.
        assert np.array_equal(mesh.colors[:, 0], mesh.colors[:, 1])
        topo = topology(mesh.vertices, mesh.faces)
        assert not topo.boundary_edges.any() and not topo.nonmanifold_edges.any()
        v, f = mesh.vertices, mesh.faces
        area = 0.5 * np.linalg.norm(
            np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1
        )
        assert 0.5 <= item["area"] <= 2.0
        assert area.sum() == pytest.approx(item["area"], rel=1e-3)
        # Both colours occur: the pattern is there.
        black = (mesh.colors[:, 0] == 0).mean()
        assert 0.05 < black < 0.95


def test_same_seed_same_bytes_other_seed_other_colours(gen, tiny, tmp_path):
    out, _ = tiny
    again = tmp_path / "again"
    gen.make_dataset(again, size="tiny", seed=3, progress=False)
    for f in sorted((out / "models").iterdir()):
        assert (again / "models" / f.name).read_bytes() == f.read_bytes(), f.name
    assert (again / "labels.csv").read_bytes() == (out / "labels.csv").read_bytes()
    assert (again / "meta.json").read_bytes() == (out / "meta.json").read_bytes()
    other = tmp_path / "other"
    gen.make_dataset(other, size="tiny", seed=4, progress=False, shapes=("bone",))
    a = (out / "models" / "stripes__bone.ply").read_bytes()
    b = (other / "models" / "stripes__bone.ply").read_bytes()
    assert len(a) == len(b) and a != b  # same tessellation, other pattern placement


def test_every_pattern_is_a_real_pattern(gen):
    # On a flat square of 8 x 8 periods every pattern inks a sizeable fraction, in pieces.
    rng = np.random.default_rng(0)
    side = np.linspace(0.0, 0.8, 161)
    x, y = np.meshgrid(side, side)
    points = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    normals = np.tile([0.0, 0.0, 1.0], (x.size, 1))
    inks = {}
    for name in gen.PATTERNS:
        ink = gen.pattern_ink(name, points, normals, 0.1, rng).reshape(x.shape)
        assert 0.15 < ink.mean() < 0.85, name
        # Many black/white changes along rows: a pattern at the period's scale.
        changes = np.abs(np.diff(ink.astype(int), axis=1)).sum() / x.shape[0]
        assert changes >= 4, name
        inks[name] = ink
    assert len(gen.PATTERNS) == 10
    assert len({ink.tobytes() for ink in inks.values()}) == 10


def test_covered_region_holds_the_fraction(gen):
    rng = np.random.default_rng(1)
    points = rng.normal(size=(5000, 3))
    weights = rng.random(5000)
    for fraction in (0.3, 0.5, 0.7):
        keep = gen.covered_region(points, weights, fraction, rng)
        assert weights[keep].sum() / weights.sum() == pytest.approx(fraction, abs=0.01)


def test_physical_sizes_scale_the_shapes_not_the_patterns(gen, tiny, tmp_path):
    out, sized = tiny  # the default: areas log-uniform in [0.5, 2]
    meta = gen.make_dataset(tmp_path / "unit", size="tiny", seed=3, areas=(1, 1), progress=False)
    assert all(m["area"] == 1.0 for m in meta["models"])
    areas = {m["shape"]: m["area"] for m in sized["models"]}
    assert all(0.5 <= a <= 2.0 for a in areas.values()) and len(set(areas.values())) == 2
    for unit, item in zip(meta["models"], sized["models"], strict=True):
        a = load_mesh(tmp_path / "unit" / unit["file"])
        b = load_mesh(out / item["file"])
        np.testing.assert_array_equal(a.faces, b.faces)  # the same tessellation, scaled
        scale = np.sqrt(item["area"])
        np.testing.assert_allclose(b.vertices, a.vertices * scale, rtol=1e-6, atol=1e-6 * scale)
        # The period stays in model units: the larger shape carries more of the pattern.
        assert not np.array_equal(a.colors, b.colors)


def test_coarse_base_is_subdivided_to_reach_the_target(gen):
    # The 8-vertex cube: remeshing it alone stops at 22,530 vertices whatever the target.
    v0, f0 = gen.base_mesh("box")
    v, f = gen.remesh(gen.normalise(v0, f0), f0, 30_000)
    assert 0.9 * 30_000 <= len(v) <= 1.1 * 30_000
    assert np.abs(gen.normalise(v, f)).max() == pytest.approx(np.abs(gen.normalise(v0, f0)).max())


def test_midpoint_subdivision_keeps_the_surface():
    from edgelbp.synthetic import subdivide_midpoint

    v0 = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
    f0 = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    v, f = subdivide_midpoint(v0, f0)
    assert v.shape == (4 + 6, 3) and f.shape == (16, 3)
    np.testing.assert_array_equal(v[:4], v0)
    t = topology(v, f)
    assert len(t.edges) == 2 * 6 + 4 * 3 and not t.boundary_edges.any()

    def signed_volume(v, f):
        return np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum() / 6

    assert signed_volume(v, f) == pytest.approx(signed_volume(v0, f0))


def test_photo_variant(gen, tmp_path):
    meta = gen.make_dataset(
        tmp_path, size="tiny", variant="photo", shapes=("bone",), progress=False, seed=0
    )
    assert [m["class"] for m in meta["models"]] == ["brick", "grass"]
    mesh = load_mesh(tmp_path / meta["models"][0]["file"])
    rgb = mesh.colors[:, :3]
    # Full colour, earthy: red above blue on average, and many distinct colours.
    assert rgb[:, 0].mean() > rgb[:, 2].mean()
    assert len(np.unique(rgb, axis=0)) > 200


def _script(name: str):
    path = SCRIPT.parent / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def test_experiment_scripts_end_to_end(tiny, tmp_path):
    data, _ = tiny
    cpp = _script("run_cpp_experiment")
    out = tmp_path / "cpp"
    assert cpp.main([str(data), "-o", str(out), "--quiet"]) == 0
    report = json.loads((out / "metrics.json").read_text())
    assert list(report["methods"]) == ["edgelbp", "meshlbp", "hist1", "hist2"]
    assert report["run"]["parameters"]["edgelbp"]["radius"] == 0.04  # 0.4 of the period
    for name in ("results.png", "pr_curves.png", "tiers_meshlbp.png", "descriptors.npz"):
        assert (out / name).stat().st_size > 0
    with np.load(out / "descriptors.npz") as d:
        assert d["edgelbp"].shape == (4, 5, 16) and d["meshlbp"].shape == (4, 7, 13)

    res = _script("run_resampling_experiment")
    out2 = tmp_path / "resampling"
    args = [str(data), "-o", str(out2), "--quiet", "--fractions", "0.6", "0.3"]
    assert res.main([*args, "--originals", str(out / "descriptors.npz")]) == 0
    rob = json.loads((out2 / "robustness.json").read_text())
    assert set(rob["settings"]) == {"run1", "run2"}
    for per in rob["settings"].values():
        for m in ("edgelbp", "meshlbp"):
            dist = np.array(per[m]["distance"])
            assert dist.shape == (4, 2) and np.all(dist >= 0)
    counts = np.array(rob["vertices"])
    assert np.all(np.abs(counts[:, 1] / counts[:, 0] - 0.6) < 0.05)
    assert (out2 / "robustness.png").read_bytes()[:4] == b"\x89PNG"
    assert "meshLBP (original" in (out2 / "table" / "metrics.md").read_text()

    # The originals read from run_cpp_experiment.py are the originals computed here.
    out3 = tmp_path / "resampling-alone"
    assert res.main([str(data), "-o", str(out3), "--quiet", "--fractions", "0.6", "0.3"]) == 0
    alone = json.loads((out3 / "robustness.json").read_text())
    for s in ("run1", "run2"):
        for m in ("edgelbp", "meshlbp"):
            assert alone["settings"][s][m]["distance"] == rob["settings"][s][m]["distance"]
    table = (out2 / "table" / "metrics.md").read_text()
    assert table == (out3 / "table" / "metrics.md").read_text()


def test_select_radius_picks_on_one_half_and_scores_the_other(gen, tmp_path):
    data = tmp_path / "four-shapes"
    shapes = ("bone", "bowl", "cup", "torus")
    gen.make_dataset(data, size="tiny", seed=1, shapes=shapes, progress=False)
    sel = _script("select_radius")
    out = tmp_path / "radius"
    assert sel.main([str(data), "-o", str(out), "--quiet", "--periods", "0.3", "0.5"]) == 0
    result = json.loads((out / "selection.json").read_text())
    assert result["pick_shapes"] == ["bone", "cup"] and result["test_shapes"] == ["bowl", "torus"]
    with np.load(out / "descriptors.npz") as d:
        names = list(d["names"])
        stacks = {k: d[k] for k in ("r0.3", "r0.5")}
    assert len(names) == 8 and stacks["r0.5"].shape == (8, 5, 16)

    # The saved descriptors are edgeLBP's at 0.3 and 0.5 periods of 0.1.
    from edgelbp.methods import feature_distance_matrix, get_method
    from edgelbp.retrieval import evaluate

    mesh = load_mesh(data / "models" / f"{names[5]}.ply")
    params = {"radius": 0.05, "rings": 5, "samples": 15}
    expect = get_method("edgelbp").describe(mesh.vertices, mesh.faces, mesh.colors, params)
    assert np.array_equal(stacks["r0.5"][5], expect)

    # Each half's scores are retrieval within that half's models alone.
    classes = np.array([n.split("__")[0] for n in names])
    test_half = np.array([n.split("__")[1] in ("bowl", "torus") for n in names])
    for key, features in stacks.items():
        m = evaluate(feature_distance_matrix(features[test_half]), classes[test_half])
        row = result["candidates"][key]
        assert row["test"]["first_tier"] == m.first_tier and row["test"]["map"] == m.map
        assert row["radius"] == {"r0.3": 0.03, "r0.5": 0.05}[key]
    best = max(
        result["candidates"].values(), key=lambda r: (r["pick"]["first_tier"], r["pick"]["map"])
    )
    assert result["chosen"]["radius"] == best["radius"]
    assert "(picked)" in (out / "selection.md").read_text()

    with pytest.raises(SystemExit, match="positive"):
        sel.main([str(data), "-o", str(tmp_path / "bad"), "--quiet", "--periods", "0"])
    assert not (tmp_path / "bad").exists()


@pytest.mark.parametrize(
    "name", ["run_cpp_experiment", "run_resampling_experiment", "select_radius"]
)
def test_experiment_scripts_name_a_missing_dataset(name, tmp_path):
    out = tmp_path / "out"
    with pytest.raises(SystemExit, match="labels.csv does not exist"):
        _script(name).main([str(tmp_path / "nowhere"), "-o", str(out), "--quiet"])
    assert not out.exists()


def test_a_set_too_small_for_a_held_out_choice_is_one_line_not_a_traceback(tiny, tmp_path):
    # was: a ParameterError traceback ("every class has a single model") from select_radius.py,
    # diagnose_relief.py and run_descriptor_variants.py on a set of two shapes
    import subprocess

    data, _ = tiny
    script = SCRIPT.parent / "select_radius.py"
    run = subprocess.run(
        [sys.executable, str(script), str(data), "-o", str(tmp_path / "r"), "--quiet"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 1
    assert "Traceback" not in run.stderr
    (line,) = [x for x in run.stderr.splitlines() if x.startswith("select_radius.py: ")]
    assert "single model" in line
