"""The relief signal (edgelbp.signals.relief) and the relief pattern set, on real meshes."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numba
import numpy as np
import plyfile
import pymeshlab
import pytest

import edgelbp
from edgelbp.errors import MeshError, ParameterError
from edgelbp.io import load_mesh
from edgelbp.radius import DEFAULT_RADIUS
from edgelbp.signals import (
    QUIET_KEEP,
    QUIET_SCALE,
    RELIEF_FITS,
    RELIEF_SCALE,
    RELIEF_SMOOTHING,
    SIGNALS,
    ball_mean,
    compute_signal,
    mean_curvature,
    relief,
    relief_fits,
)

REPO = Path(__file__).resolve().parents[1]
SAMPLES = Path(pymeshlab.__file__).parent / "tests" / "sample_meshes"
EDGE = 0.39  # about the mean edge length of the sample bunny (bunny10k_textured.obj)


def sphere(subdiv: int = 5) -> tuple[np.ndarray, np.ndarray]:
    ms = pymeshlab.MeshSet()
    ms.create_sphere(subdiv=subdiv)
    m = ms.current_mesh()
    return m.vertex_matrix().astype(np.float64), m.face_matrix().astype(np.int64)


def bumpy_sphere(k: int = 20, amplitude: float = 0.01):
    """The unit sphere displaced along its normals by amplitude sin(k theta) sin(k phi)."""
    v, f = sphere()
    theta = np.arctan2(v[:, 1], v[:, 0])
    phi = np.arccos(np.clip(v[:, 2], -1.0, 1.0))
    height = amplitude * np.sin(k * theta) * np.sin(k * phi)
    return v * (1.0 + height)[:, None], f, height


@pytest.fixture(scope="module")
def bunny():
    mesh = load_mesh(SAMPLES / "bunny10k_textured.obj")
    return mesh.vertices, mesh.faces


@pytest.mark.parametrize("fit", ["quadric", "plane"])
def test_height_follows_an_imposed_sinusoid(fit):
    # Wavelength 2 pi / 20 = 0.31, about 10 edges; a fit over 0.2 sees the bump, not the ring.
    v, f, height = bumpy_sphere()
    h = relief(v, f, scale=0.2, fit=fit)
    assert np.corrcoef(h, height)[0, 1] > 0.9
    # The one-ring mean curvature of the same mesh is noisier: the fit does better.
    assert np.corrcoef(h, height)[0, 1] > np.corrcoef(mean_curvature(v, f), height)[0, 1]


def test_smooth_sphere_is_flat_relief():
    v, f, _ = bumpy_sphere()
    bumpy = relief_fits(v, f, scale=0.2)
    smooth = relief_fits(*sphere(), scale=0.2)
    # Near-constant: each column varies 20 times less on the smooth sphere than on the bumpy.
    assert np.all(smooth.std(axis=0) < 0.05 * bumpy.std(axis=0))
    assert abs(smooth[:, RELIEF_FITS["quadric"]].mean()) < 1e-3  # the quadric takes the sphere


def test_outward_bump_is_positive():
    v, f = sphere()
    top = v[:, 2] > 0.95
    v2 = v.copy()
    v2[top] *= 1.02  # a raised cap, 0.02 high
    h = relief(v2, f, scale=0.3, fit="plane")
    assert h[np.argmax(v[:, 2])] > 0.02 / 0.3 * 0.5
    flipped = relief(v2, f[:, ::-1], scale=0.3, fit="plane")  # inward normals: sign flips
    np.testing.assert_allclose(flipped, -h, atol=1e-12)


def test_rigid_motion_and_uniform_scale(bunny):
    v, f = bunny
    scale = 0.04 * np.linalg.norm(np.ptp(v, axis=0))
    q, _ = np.linalg.qr(np.random.default_rng(3).normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))  # a rotation, not a reflection
    moved = v @ q.T + np.array([0.3, -2.0, 5.0])
    base = relief_fits(v, f, scale=scale)
    np.testing.assert_allclose(relief_fits(moved, f, scale=scale), base, atol=1e-8)
    np.testing.assert_allclose(relief_fits(3.0 * v, f, scale=3.0 * scale), base, atol=1e-8)
    assert base[:, 1].std() > 1e-3  # a real signal, not zeros


def test_default_scale_is_tied_to_the_default_radius(bunny):
    v, f = bunny
    expected = relief(
        v, f, scale=RELIEF_SCALE * DEFAULT_RADIUS.resolve(v), smoothing=RELIEF_SMOOTHING
    )
    np.testing.assert_array_equal(relief(v, f), expected)
    np.testing.assert_array_equal(compute_signal("relief", v, f), expected)


def test_same_bits_for_any_thread_count(bunny):
    v, f = bunny
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = relief_fits(v, f, scale=0.01)
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        many = relief_fits(v, f, scale=0.01)
    finally:
        numba.set_num_threads(before)
    np.testing.assert_array_equal(one, many)


def test_unsmoothed_relief_is_the_fit_itself(bunny):
    # smoothing=0 is the signal of the first relief tables, bit for bit.
    v, f = bunny
    fits = relief_fits(v, f, scale=3 * EDGE)
    for fit, column in RELIEF_FITS.items():
        np.testing.assert_array_equal(
            relief(v, f, scale=3 * EDGE, fit=fit, smoothing=0), fits[:, column]
        )


def test_ball_mean_is_a_weighted_mean(bunny):
    v, f = bunny
    np.testing.assert_allclose(ball_mean(v, f, np.full(len(v), 2.5), 2 * EDGE), 2.5, rtol=1e-12)
    noise = np.random.default_rng(1).normal(size=len(v))
    smooth = ball_mean(v, f, noise, 2 * EDGE)
    # A mean over about a dozen vertices: the noise's spread falls by a factor of 2 at least,
    # and every value stays inside the range of what it averages.
    assert smooth.std() < 0.5 * noise.std()
    assert noise.min() <= smooth.min() and smooth.max() <= noise.max()
    # Affine in h: the mean of a h + b is a mean(h) + b.
    np.testing.assert_allclose(ball_mean(v, f, 3 * noise + 1, 2 * EDGE), 3 * smooth + 1, atol=1e-12)
    # A radius below every edge leaves each vertex alone.
    np.testing.assert_array_equal(ball_mean(v, f, noise, 1e-9), noise)
    for bad in (0.0, None, np.nan):
        with pytest.raises(ParameterError, match="radius must be a positive finite length"):
            ball_mean(v, f, noise, bad)
    with pytest.raises(edgelbp.errors.SignalError, match="one value per vertex"):
        ball_mean(v, f, noise[:-1], 2 * EDGE)


def test_smoothing_is_a_low_pass_of_the_height(bunny):
    v, f = bunny
    raw = relief(v, f, scale=6 * EDGE, smoothing=0)
    smooth = relief(v, f, scale=6 * EDGE, smoothing=0.5)
    np.testing.assert_allclose(smooth, ball_mean(v, f, raw, 3 * EDGE), atol=1e-15)
    # Smoother: the differences across the mesh's edges shrink.
    e = f[:, [0, 1]]
    assert np.abs(np.diff(smooth[e], axis=1)).mean() < 0.7 * np.abs(np.diff(raw[e], axis=1)).mean()


def test_smoothing_keeps_a_bump_and_drops_tessellation_noise():
    # The bumpy sphere with each vertex jittered along its normal by a quarter of an edge: the
    # low-pass at half the fit's scale follows the imposed bump better than the raw height.
    v, f, height = bumpy_sphere()
    jitter = np.random.default_rng(0).uniform(-0.25, 0.25, len(v)) * 0.06
    noisy = v * (1.0 + jitter)[:, None]
    raw = relief(noisy, f, scale=0.12, smoothing=0)
    smooth = relief(noisy, f, scale=0.12, smoothing=0.5)
    assert np.corrcoef(smooth, height)[0, 1] > np.corrcoef(raw, height)[0, 1] + 0.1


def test_experiment_candidates_are_the_library_signals(bunny):
    # run_cpp_experiment.py --select scores relief_candidates: each must be what relief() gives.
    sys.path.insert(0, str(REPO / "scripts"))
    from run_cpp_experiment import parse_relief_key, relief_candidates

    v, f = bunny
    cands = relief_candidates(v, f, 4 * EDGE, (1.0, 0.7), ("quadric", "plane"), (0.0, 0.5))
    assert len(cands) == 8
    for key, h in cands.items():
        p = parse_relief_key(key)
        expected = relief(v, f, scale=p["scale"] * 4 * EDGE, fit=p["fit"], smoothing=p["smoothing"])
        np.testing.assert_array_equal(h, expected)


@pytest.mark.parametrize("smoothing", [-0.1, np.nan, np.inf, "0.2", True, None])
def test_bad_smoothing(bunny, smoothing):
    with pytest.raises(ParameterError, match="smoothing must be a finite fraction"):
        relief(*bunny, scale=3 * EDGE, smoothing=smoothing)


def test_smoothed_relief_same_bits_for_any_thread_count(bunny):
    v, f = bunny
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = relief(v, f, scale=3 * EDGE, smoothing=0.5)
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        many = relief(v, f, scale=3 * EDGE, smoothing=0.5)
    finally:
        numba.set_num_threads(before)
    np.testing.assert_array_equal(one, many)


@pytest.mark.parametrize("scale", [0.0, -1.0, np.nan, np.inf, "1", True])
def test_bad_scale(bunny, scale):
    with pytest.raises(ParameterError, match="scale"):
        relief(*bunny, scale=scale)


def test_bad_fit_and_mesh(bunny):
    with pytest.raises(ParameterError, match="unknown relief fit 'cubic'"):
        relief(*bunny, fit="cubic")
    v, f = bunny
    with pytest.raises(MeshError):
        relief(v, f + len(v), scale=0.01)
    with pytest.raises(MeshError):
        relief(v[:, :2], f, scale=0.01)


def test_describe_with_the_relief_signal(bunny):
    v, f = bunny
    radius = 0.04 * np.linalg.norm(np.ptp(v, axis=0))
    d = edgelbp.describe(v, f, signal="relief", radius=radius, pool="all")
    assert "relief" in SIGNALS and d.signal == "relief"
    np.testing.assert_allclose(d.matrix.sum(axis=1), 1.0)
    assert d.n_admissible > 0.5 * len(v)


def test_relief_is_fitted_at_the_descriptors_radius(bunny):
    # describe(signal='relief', radius=R) fits at RELIEF_SCALE * R, whatever R is: at a radius
    # other than the default it is not the default-scale signal.
    v, f = bunny
    radius = 0.02 * np.linalg.norm(np.ptp(v, axis=0))
    d = edgelbp.describe(v, f, signal="relief", radius=radius, pool="all")
    own = edgelbp.describe(v, f, h=relief(v, f, scale=RELIEF_SCALE * radius), radius=radius)
    default = edgelbp.describe(v, f, h=relief(v, f), radius=radius)
    assert np.array_equal(d.matrix, own.matrix)
    assert not np.array_equal(d.matrix, default.matrix)


def test_cli_signal_relief(tmp_path):
    out = tmp_path / "codes.ply"
    run = subprocess.run(
        [sys.executable, "-m", "edgelbp.cli", "codes", str(SAMPLES / "bone.ply"), "-o", str(out)]
        + ["--signal", "relief"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert run.returncode == 0, run.stderr
    quality = plyfile.PlyData.read(str(out))["vertex"]["quality"]
    assert len(np.unique(quality)) > 3


# --- the relief pattern set (scripts/make_pattern_dataset.py --relief) --------------------


@pytest.fixture(scope="module")
def gen():
    path = REPO / "scripts" / "make_pattern_dataset.py"
    spec = importlib.util.spec_from_file_location("make_pattern_dataset", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def relief_set(gen, tmp_path_factory):
    out = tmp_path_factory.mktemp("relief")
    assert gen.main(["--relief", "--size", "tiny", "-o", str(out), "--quiet"]) == 0
    return out


def test_relief_set_writes_plain_plys_with_labels(relief_set, gen):
    rows = (relief_set / "labels.csv").read_text().splitlines()
    spec = gen.RELIEF_SIZES["tiny"]
    assert rows[0] == "name,class"
    assert len(rows) - 1 == len(spec["patterns"]) * len(spec["shapes"])
    meta = json.loads((relief_set / "meta.json").read_text())
    assert meta["kind"] == "relief" and meta["radius"] == pytest.approx(7 * spec["edge"])
    for row in rows[1:]:
        name, cls = row.split(",")
        assert name.startswith(cls + "__")
        path = relief_set / "models" / f"{name}.ply"
        header = path.read_bytes()[:400].split(b"end_header")[0]
        assert b"red" not in header  # no colour: the pattern is in the geometry only
        mesh = load_mesh(path)
        assert mesh.colors is None and mesh.n_vertices > 500


def test_relief_set_carries_the_pattern_in_the_geometry(relief_set, gen):
    # Offsets of the model's vertices from the undisplaced shape, along its normals (nearest
    # vertex): the relief moves them by a good share of the amplitude, and never much beyond.
    from scipy.spatial import cKDTree

    edge = gen.RELIEF_SIZES["tiny"]["edge"]
    amplitude = gen.RELIEF_SIZES["tiny"]["amplitudes"][0] * edge
    v0, f0, _ = gen.relief_shape("bone", edge, 0, gen.AREAS)
    n0 = edgelbp.mesh.vertex_normals(v0, f0)
    mesh = load_mesh(relief_set / "models" / "brick__bone__w3a0.5.ply")
    _, near = cKDTree(v0).query(mesh.vertices)
    offset = np.abs(np.einsum("ij,ij->i", mesh.vertices - v0[near], n0[near]))
    assert 0.1 * amplitude < offset.mean() < amplitude
    assert np.percentile(offset, 99) < 1.5 * amplitude


def test_band_pass_sees_more_pattern_than_shape(relief_set, gen):
    # The relief signal of a model is the pattern's part plus the shape's own (the same signal
    # on the undisplaced shape). The pick half's band-pass (quadric at 0.7 R_max, low-pass at
    # half of that) keeps more pattern per unit of shape than the unsmoothed 1.0 R_max.
    from scipy.spatial import cKDTree

    meta = json.loads((relief_set / "meta.json").read_text())
    v0, f0, _ = gen.relief_shape("bone", meta["edge"], 0, gen.AREAS)
    mesh = load_mesh(relief_set / "models" / "brick__bone__w3a0.5.ply")
    near = cKDTree(v0).query(mesh.vertices)[1]

    def pattern_to_shape(**kw):
        own = relief(v0, f0, **kw)[near]
        return (relief(mesh.vertices, mesh.faces, **kw) - own).std() / own.std()

    r = meta["radius"]
    band = pattern_to_shape(scale=0.7 * r, smoothing=0.5)
    plain = pattern_to_shape(scale=r, smoothing=0)
    assert band > 1.2 * plain > 0


def test_relief_set_is_reproducible(relief_set, gen, tmp_path):
    assert gen.main(["--relief", "--size", "tiny", "-o", str(tmp_path), "--quiet"]) == 0
    for path in (relief_set / "models").iterdir():
        assert (tmp_path / "models" / path.name).read_bytes() == path.read_bytes()


def test_relief_set_bad_arguments(gen, tmp_path):
    with pytest.raises(SystemExit):
        gen.main(["--relief", "--size", "tiny", "-o", str(tmp_path), "--edge", "-1"])
    with pytest.raises(SystemExit, match="unknown pattern"):
        gen.main(["--relief", "--size", "tiny", "-o", str(tmp_path), "--patterns", "nope"])


def test_plugin_signal_relief():
    import edgelbp.plugin  # noqa: F401  # registers the filters on pymeshlab.MeshSet

    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(SAMPLES / "bone.ply"))
    out = ms.compute_scalar_by_edgelbp_per_vertex(
        radius=pymeshlab.PercentageValue(4.0), signal="relief"
    )
    mesh = load_mesh(SAMPLES / "bone.ply")
    expected = edgelbp.describe(mesh.vertices, mesh.faces, signal="relief", radius=out["radius"])
    np.testing.assert_allclose(out["descriptor"], expected.matrix)


def test_cpp_experiment_on_the_relief_set(relief_set, tmp_path):
    run = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "run_cpp_experiment.py"), str(relief_set)]
        + ["-o", str(tmp_path), "--quiet"],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert run.returncode == 0, run.stderr
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    table = (tmp_path / "metrics.md").read_text()
    for method in (
        "edgeLBP relief", "edgeLBP relief, R_max alone", "edgeLBP relief, every vertex",
        "edgeLBP shape_index", "meshLBP relief", "meshLBP relief, quiet facets", "Hist relief",
        "Hist shape_index, quiet vertices",
    ):  # fmt: skip
        assert f"| {method} |" in table
    assert metrics["run"]["pool"] == {
        "scale": QUIET_SCALE, "keep": QUIET_KEEP, "radii": [0.5, 1.0], "codes": "sum"
    }  # fmt: skip
    assert metrics["run"]["relief"]["fit"] == "quadric"
    assert metrics["run"]["relief"]["scale"] == pytest.approx(RELIEF_SCALE * 7 * 0.03)
    assert metrics["run"]["relief"]["smoothing"] == RELIEF_SMOOTHING
    select = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "run_cpp_experiment.py"), str(relief_set)]
        + ["-o", str(tmp_path / "s"), "--select"],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert select.returncode != 0 and "at least four shapes" in select.stderr
