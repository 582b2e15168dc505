"""Which vertices a descriptor counts (describe's pool; edgelbp.signals.quiet_vertices)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from test_relief import REPO, SAMPLES, sphere

import edgelbp
from edgelbp import Descriptor, edge_lbp
from edgelbp.archive import load_descriptor_collection
from edgelbp.descriptor import histogram_matrix
from edgelbp.errors import ParameterError
from edgelbp.io import compute_codes, load_mesh
from edgelbp.signals import QUIET_KEEP, QUIET_SCALE, quiet_vertices, relief


@pytest.fixture(scope="module")
def bunny():
    mesh = load_mesh(SAMPLES / "bunny10k_textured.obj")
    radius = 0.04 * float(np.linalg.norm(np.ptp(mesh.vertices, axis=0)))
    return mesh, radius, relief(mesh.vertices, mesh.faces, scale=radius)


def bump_on_a_patterned_sphere():
    """A unit sphere carrying small bumps everywhere (the pattern) and one large bump of the
    shape's own about its north pole (an ear, a lip); and which vertices the large bump covers."""
    v, f = sphere()
    theta = np.arctan2(v[:, 1], v[:, 0])
    phi = np.arccos(np.clip(v[:, 2], -1.0, 1.0))
    pattern = 0.01 * np.sin(20 * theta) * np.sin(20 * phi)
    own = 0.12 * np.exp(-((phi / 0.3) ** 2))
    return v * (1.0 + pattern + own)[:, None], f, phi < 0.45


def test_quiet_vertices_leave_out_the_shapes_own_detail():
    v, f, detail = bump_on_a_patterned_sphere()
    radius = 0.12  # a few of the pattern's periods (0.31) across, as R_max is chosen
    h = relief(v, f, scale=radius)
    quiet = quiet_vertices(v, f, h, radius)
    assert abs(quiet.mean() - QUIET_KEEP) < 0.01
    # The large bump's vertices are kept far less often than the others.
    assert quiet[detail].mean() < 0.25 * quiet[~detail].mean()


def test_quiet_vertices_are_the_lowest_ball_energy_among_the_ranked(bunny):
    mesh, radius, h = bunny
    v, f = mesh.vertices, mesh.faces
    energy = edgelbp.signals.ball_mean(v, f, h * h, QUIET_SCALE * radius)
    among = np.arange(len(v)) % 3 != 0
    quiet = quiet_vertices(v, f, h, radius, among=among)
    assert not quiet[~among].any()
    assert abs(quiet.sum() - QUIET_KEEP * among.sum()) <= 1
    assert energy[quiet].max() <= energy[among & ~quiet].min()
    everyone = quiet_vertices(v, f, h, radius, keep=1.0)
    assert everyone.all()


def test_relief_descriptor_pools_its_quiet_admissible_vertices(bunny):
    mesh, radius, h = bunny
    v, f = mesh.vertices, mesh.faces
    d = edgelbp.describe(v, f, signal="relief", radius=radius)
    assert d.pool == "quiet"
    # By hand: the codes of every vertex, counted where admissible and quiet.
    res = edge_lbp(v, f, h, radius)
    quiet = quiet_vertices(v, f, h, radius, among=res.admissible)
    assert np.array_equal(d.matrix, histogram_matrix(res.values, res.admissible & quiet, 15))
    assert d.n_admissible == int((res.admissible & quiet).sum())
    assert (
        QUIET_KEEP * res.n_admissible - 1 <= d.n_admissible < (QUIET_KEEP + 0.02) * res.n_admissible
    )
    # Every vertex, as before pools existed: the histogram of every admissible vertex.
    every = edgelbp.describe(v, f, signal="relief", radius=radius, pool="all")
    assert every.pool == "all" and every.n_admissible == res.n_admissible
    assert np.array_equal(every.matrix, histogram_matrix(res.values, res.admissible, 15))
    assert not np.array_equal(every.matrix, d.matrix)
    # A mask of the caller's, and the same mask as 'quiet' gives the same numbers.
    own = edgelbp.describe(v, f, h=h, signal="relief", radius=radius, pool=quiet)
    assert own.pool == "custom" and np.array_equal(own.matrix, d.matrix)
    # Colour signals pool every vertex by default, as the paper does.
    assert edgelbp.describe(v, f, mesh.colors, radius=radius).pool == "all"


def test_compute_codes_pools_the_descriptor_not_the_codes(bunny):
    mesh, radius, _ = bunny
    quiet = compute_codes(mesh, radius=radius, signal="relief")
    every = compute_codes(mesh, radius=radius, signal="relief", pool="all")
    assert quiet.descriptor.pool == "quiet" and every.descriptor.pool == "all"
    assert quiet.descriptor == edgelbp.describe(
        mesh.vertices, mesh.faces, signal="relief", radius=radius, name=mesh.name
    )
    # The per-vertex codes (the PLY's) are every admissible vertex's either way.
    for field in ("values", "admissible", "reason"):
        assert np.array_equal(getattr(quiet.result, field), getattr(every.result, field))


def test_pool_is_saved_and_loaded(bunny, tmp_path):
    mesh, radius, _ = bunny
    d = edgelbp.describe(mesh.vertices, mesh.faces, signal="relief", radius=radius)
    assert Descriptor.load(d.save(tmp_path / "q.npz")) == d
    assert Descriptor.from_dict(d.to_dict()) == d
    every = edgelbp.describe(mesh.vertices, mesh.faces, mesh.colors, radius=radius)
    # A descriptor of every vertex is written as before pools existed (no 'pool' key).
    with np.load(every.save(tmp_path / "a.npz")) as archive:
        header = json.loads(str(archive["parameters"]))
    assert "pool" not in header and header["version"] == 1
    assert Descriptor.load(tmp_path / "a.npz").pool == "all"


def test_bad_pools(bunny):
    mesh, radius, h = bunny
    v, f = mesh.vertices, mesh.faces
    for pool, words in (
        ("loud", "unknown pool 'loud'"),
        (np.ones(3, bool), "one value per vertex (5051)"),
        (np.ones(len(v)), "bool array"),
        (np.zeros(len(v), bool), "selects no vertex"),
    ):
        with pytest.raises(ParameterError, match=words.replace("(", r"\(").replace(")", r"\)")):
            edgelbp.describe(v, f, h=h, radius=radius, pool=pool)
    with pytest.raises(ParameterError, match="'lab' has 3 channels"):
        edgelbp.describe(v, f, mesh.colors, signal="lab", radius=radius, pool="quiet")
    for kw in ({"keep": 0}, {"keep": 1.5}, {"scale": -1.0}, {"scale": True}):
        with pytest.raises(ParameterError, match="out of range"):
            quiet_vertices(v, f, h, radius, **kw)
    with pytest.raises(ParameterError, match="among must be a bool array"):
        quiet_vertices(v, f, h, radius, among=np.zeros(len(v), bool))


def _cli(*args: object) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "edgelbp", *map(str, args)], capture_output=True, text=True
    )


def test_cli_pool_and_an_archive_of_another_pool(tmp_path):
    bone, bunny = SAMPLES / "bone.ply", SAMPLES / "bunny10k_textured.obj"
    proc = _cli("codes", bunny, "-o", tmp_path / "b.ply", "--signal", "relief")
    assert proc.returncode == 0, proc.stderr
    assert "4,569 of 5,051 vertices admissible (the descriptor counts the quiet 1,371)" in (
        proc.stdout
    )
    archive = tmp_path / "every.npz"
    proc = _cli("describe", bone, "-o", archive, "--signal", "relief", "--pool", "all")
    assert proc.returncode == 0, proc.stderr
    assert load_descriptor_collection(archive).descriptors[0].pool == "all"
    # Appending relief descriptors of the default (quiet) pool is refused before any work.
    proc = _cli("describe", bunny, "--append", archive, "--signal", "relief")
    assert proc.returncode == 2
    assert "pool all in the archive, quiet here" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    proc = _cli("codes", bunny, "-o", tmp_path / "c.ply", "--signal", "lab", "--pool", "quiet")
    assert proc.returncode == 2 and "'lab' has 3 channels" in proc.stderr


def test_experiment_pool_candidates_are_the_library_pools(bunny):
    # run_cpp_experiment.py --select scores quiet_masks: each must be what quiet_vertices gives.
    sys.path.insert(0, str(REPO / "scripts"))
    from run_cpp_experiment import quiet_masks

    mesh, radius, h = bunny
    v, f = mesh.vertices, mesh.faces
    admissible = edge_lbp(v, f, h, radius).admissible
    masks = quiet_masks(v, f, h, radius, admissible, (1.0, 2.0), (0.4, 1.0))
    for (scale, keep), mask in masks.items():
        quiet = quiet_vertices(v, f, h, radius, scale=scale, keep=keep, among=admissible)
        assert np.array_equal(mask, quiet), (scale, keep)


def test_filters_pool_as_describe_does():
    import pymeshlab

    import edgelbp.plugin  # noqa: F401  # registers the filters on pymeshlab.MeshSet

    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(SAMPLES / "bone.ply"))
    quiet = ms.compute_scalar_by_edgelbp_per_vertex(signal="relief")
    every = ms.compute_scalar_by_edgelbp_per_vertex(signal="relief", pool="all")
    mesh = load_mesh(SAMPLES / "bone.ply")
    for out, pool in ((quiet, "quiet"), (every, "all")):
        expected = edgelbp.describe(
            mesh.vertices, mesh.faces, signal="relief", radius=out["radius"], pool=pool
        )
        assert out["pool"] == pool and out["n_admissible"] == expected.n_admissible
        np.testing.assert_array_equal(out["descriptor"], expected.matrix)
    ms.load_new_mesh(str(SAMPLES / "bone.ply"))
    distances = ms.get_edgelbp_distance_matrix(signal="relief")
    assert distances["pool"] == "quiet"
    assert distances["distance_matrix"][0, 1] == 0.0  # the same mesh twice
    with pytest.raises(pymeshlab.PyMeshLabException, match="unknown pool 'loud'"):
        ms.compute_scalar_by_edgelbp_per_vertex(signal="relief", pool="loud")


def test_quiet_pool_of_several_radii_ranks_at_the_largest(bunny):
    mesh, radius, h = bunny
    v, f = mesh.vertices, mesh.faces
    d = edgelbp.describe(v, f, h=h, signal="relief", radius=[radius / 2, radius])
    half, full = edge_lbp(v, f, h, radius / 2), edge_lbp(v, f, h, radius)
    quiet = quiet_vertices(v, f, h, radius, among=full.admissible)
    expected = np.vstack(
        [histogram_matrix(r.values, r.admissible & quiet, 15) for r in (half, full)]
    )
    assert d.pool == "quiet" and np.array_equal(d.matrix, expected)
