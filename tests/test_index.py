"""The nearest-neighbour index (edgelbp.index, `edgelbp index build`, `retrieve` through it).

Exact mode is compared with the brute-force ranking itself, ``argsort(distance_matrix(...),
kind='stable')``, on real descriptors of PyMeshLab's sample meshes and on Dirichlet stacks full
of ties; HNSW with its recall. The CLI runs in subprocesses on real files; the missing-faiss
case in a fresh interpreter where ``import faiss`` fails.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pymeshlab
import pytest
from tqdm import tqdm

from edgelbp.archive import load_descriptor_collection, save_descriptor_collection
from edgelbp.distances import distance_matrix
from edgelbp.errors import IncompatibleDescriptorsError, ParameterError
from edgelbp.index import (
    HNSW_EF_LADDER,
    HNSW_M,
    PQ_K_FACTOR_LADDER,
    DescriptorIndex,
    StaleIndexError,
    brute_force,
    default_index_path,
    exact_distances,
    nearest,
)
from edgelbp.io import compute_codes, load_mesh

REPO = Path(__file__).resolve().parent.parent
SAMPLES = Path(pymeshlab.__file__).parent / "tests" / "sample_meshes"
MESHES = ("bunny10k_textured.obj", "colored_airplane.ply", "bone.ply", "cow.obj")
SIGNALS = {"bunny10k_textured.obj": "lightness", "colored_airplane.ply": "lightness"}
METRICS = ("bhattacharyya", "euclidean")


def reference(queries: np.ndarray, archive: np.ndarray, metric: str, k: int, exclude=None):
    """The ranking of distance_matrix (stable argsort: ties by index), with identical
    descriptors tied: distance_matrix's Gram form may round two copies of one descriptor one
    unit in the last place apart, depending on their positions in the batch."""
    _, group = np.unique(archive.reshape(len(archive), -1), axis=0, return_inverse=True)
    group = group.ravel()
    out = []
    for i, row in enumerate(distance_matrix(queries, metric=metric, others=archive)):
        tied = np.full(group.max() + 1, np.inf)
        np.minimum.at(tied, group, row)
        order = np.lexsort((np.arange(len(row)), tied[group]))
        if exclude is not None:
            order = order[order != exclude[i]]
        out.append(order[:k])
    return np.array(out)


def dirichlet(n: int, seed: int, rings: int = 5, bins: int = 16) -> np.ndarray:
    return np.random.default_rng(seed).dirichlet(np.ones(bins), size=(n, rings))


@pytest.fixture(scope="module")
def real_collection(tmp_path_factory) -> tuple[Path, list]:
    """PyMeshLab's sample meshes described at three radii, with a duplicate model: a real
    archive whose duplicates tie exactly."""
    descriptors, files = [], []
    for name in MESHES:
        mesh = load_mesh(SAMPLES / name)
        for radius in ("3%", "4%", "6%"):
            codes = compute_codes(mesh, radius=radius, signal=SIGNALS.get(name, "shape_index"))
            d = codes.descriptor
            descriptors.append(type(d)(**{**d.__dict__, "name": f"{Path(name).stem}_{radius}"}))
            files.append(str(SAMPLES / name))
    # Two copies of the cow at 4%: an exact tie at every distance.
    cow = descriptors[MESHES.index("cow.obj") * 3 + 1]
    descriptors.append(type(cow)(**{**cow.__dict__, "name": "cow_copy"}))
    files.append(str(SAMPLES / "cow.obj"))
    path = tmp_path_factory.mktemp("real") / "archive.npz"
    save_descriptor_collection(path, descriptors, files=files, parameters={"radius": "mixed"})
    return path, descriptors


# --- exact mode is the brute-force ranking ----------------------------------------------------


@pytest.mark.parametrize("metric", METRICS)
def test_exact_ranking_is_distance_matrix_ranking_on_real_descriptors(real_collection, metric):
    path, _ = real_collection
    collection = load_descriptor_collection(path)
    stack = collection.matrices
    index = DescriptorIndex.build(collection, metric, mode="exact")
    n = len(stack)
    for k in (1, 5, n - 1):
        res = index.search(stack, k, exclude=np.arange(n))
        expected = reference(stack, stack, metric, k, exclude=np.arange(n))
        np.testing.assert_array_equal(res.indices, expected)
        matrix = distance_matrix(stack, metric=metric)
        np.testing.assert_allclose(
            res.distances, np.take_along_axis(matrix, expected, 1), rtol=1e-12, atol=1e-14
        )
    # the cow and its copy tie for every query: the lower position comes first
    cow, copy = collection.index("cow_4%"), collection.index("cow_copy")
    full = index.search(stack[0], n).indices[0].tolist()
    assert full.index(cow) == full.index(copy) - 1


@pytest.mark.parametrize("metric", METRICS)
def test_exact_ranking_with_ties_on_dirichlet_stacks(metric):
    base = dirichlet(1500, seed=1)
    rng = np.random.default_rng(2)
    # 40% duplicates scattered over the archive, and one descriptor repeated 300 times: its
    # tie group is far longer than the first candidate list, so the exactness check must grow it.
    archive = np.concatenate([base, base[rng.integers(0, 1500, 1000)], np.repeat(base[:1], 300, 0)])
    archive = archive[rng.permutation(len(archive))]
    queries = np.concatenate([dirichlet(60, seed=3), base[:40], base[rng.integers(0, 1500, 20)]])
    index = DescriptorIndex.build(archive, metric, mode="exact")
    for k in (1, 10, 400):
        res = index.search(queries, k)
        np.testing.assert_array_equal(res.indices, reference(queries, archive, metric, k))
    # and bit for bit what retrieve's brute force gives, distances included
    for q, got_i, got_d in zip(queries, res.indices, res.distances, strict=True):
        want_i, want_d = brute_force(q, archive, metric, 400)
        np.testing.assert_array_equal(got_i, want_i)
        np.testing.assert_array_equal(got_d, want_d)
    group = np.flatnonzero(np.all(archive == base[0], axis=(1, 2)))
    top = index.search(base[0], len(group)).indices[0]
    np.testing.assert_array_equal(top, group)  # distance 0, in archive order


def test_exact_ranking_is_the_same_for_any_thread_count():
    archive = dirichlet(3000, seed=4)
    queries = dirichlet(50, seed=5)
    index = DescriptorIndex.build(archive, mode="exact")
    one = index.search(queries, 10, threads=1)
    two = index.search(queries, 10, threads=2)
    np.testing.assert_array_equal(one.indices, two.indices)
    np.testing.assert_array_equal(one.distances, two.distances)


# --- HNSW ------------------------------------------------------------------------------------


def recall_of(res, exact) -> float:
    return np.mean([len(set(a) & set(b)) / 10 for a, b in zip(res.indices, exact, strict=True)])


@pytest.mark.parametrize("metric", METRICS)
def test_hnsw_recall_at_10_on_random_descriptors(metric):
    archive = dirichlet(4000, seed=6)
    queries = dirichlet(200, seed=7)
    index = DescriptorIndex.build(archive, metric, mode="hnsw")
    # efSearch calibrated at build: the smallest of the ladder reaching recall 0.99 on members
    assert index.mode == "hnsw" and index.hnsw["M"] == HNSW_M
    assert index.hnsw["ef_search"] in HNSW_EF_LADDER and index.hnsw["recall"] >= 0.99
    exact = reference(queries, archive, metric, 10)
    assert recall_of(index.search(queries, 10), exact) >= 0.98  # fresh queries: near it
    smaller = HNSW_EF_LADDER[HNSW_EF_LADDER.index(index.hnsw["ef_search"]) - 1]
    assert (
        DescriptorIndex.build(archive, metric, mode="hnsw", recall=0.9).hnsw["ef_search"] <= smaller
    )
    assert index.search(queries, 10, ef_search=smaller) is not None
    assert recall_of(index.search(queries, 10, ef_search=16), exact) < 0.99  # it needed more
    res = index.search(queries, 10)
    # the distances reported are the package's own, of the candidates found
    matrix = distance_matrix(queries, metric=metric, others=archive)
    np.testing.assert_allclose(
        res.distances, np.take_along_axis(matrix, res.indices, 1), rtol=1e-12, atol=1e-14
    )


@pytest.mark.parametrize("metric", METRICS)
def test_pq_scan_recall_and_exact_distances(metric):
    archive = dirichlet(4000, seed=11)
    queries = dirichlet(200, seed=12)
    index = DescriptorIndex.build(archive, metric, mode="pq")
    assert index.mode == "pq" and index.pq["m"] == 40 and index.pq["nlist"] == 0
    assert index.pq["k_factor"] in PQ_K_FACTOR_LADDER and index.pq["recall"] >= 0.99
    exact = reference(queries, archive, metric, 10)
    res = index.search(queries, 10)
    assert recall_of(res, exact) >= 0.98
    assert recall_of(index.search(queries, 10, k_factor=1), exact) < 0.9  # the re-rank matters
    # the distances are the package's own, bit for bit those of brute force
    for q, got_i, got_d in zip(queries, res.indices, res.distances, strict=True):
        np.testing.assert_array_equal(got_d, exact_distances(q, archive[got_i], metric))
    # a fixed k_factor skips the calibration; an odd dimension (5 x 17 'riu2' bins) is padded
    fixed = DescriptorIndex.build(dirichlet(2000, seed=13, bins=17), metric, mode="pq", k_factor=40)
    assert fixed.pq["k_factor"] == 40 and "recall" not in fixed.pq and fixed.pq["m"] == 43
    odd = dirichlet(100, seed=14, bins=17)
    exact = reference(odd, dirichlet(2000, seed=13, bins=17), metric, 10)
    assert recall_of(fixed.search(odd, 10), exact) >= 0.98


def test_pq_inverted_file_scans_nprobe_cells():
    archive = dirichlet(3000, seed=15)
    queries = dirichlet(100, seed=16)
    index = DescriptorIndex.build(archive, mode="pq", nlist=32, nprobe=32, k_factor=40)
    assert (index.pq["nlist"], index.pq["nprobe"]) == (32, 32)
    exact = reference(queries, archive, "bhattacharyya", 10)
    every = recall_of(index.search(queries, 10), exact)
    assert every >= 0.98 and recall_of(index.search(queries, 10, nprobe=1), exact) < every
    with pytest.raises(ParameterError, match="nlist must be at most"):
        DescriptorIndex.build(archive[:10], mode="pq", nlist=11)


def test_pq_index_is_the_same_file_for_any_thread_count(tmp_path):
    archive = dirichlet(3000, seed=17)
    a = DescriptorIndex.build(archive, mode="pq", threads=1).save(tmp_path / "a.index")
    b = DescriptorIndex.build(archive, mode="pq", threads=2).save(tmp_path / "b.index")
    assert a.read_bytes() == b.read_bytes()


def test_hnsw_graph_on_one_thread_is_the_same_file_every_time(tmp_path):
    archive = dirichlet(1500, seed=10)
    a = DescriptorIndex.build(archive, mode="hnsw", threads=1).save(tmp_path / "a.index")
    b = DescriptorIndex.build(archive, mode="hnsw", threads=1).save(tmp_path / "b.index")
    assert a.read_bytes() == b.read_bytes()


def test_auto_mode_follows_the_size_threshold(monkeypatch):
    import edgelbp.index as module

    archive = dirichlet(3000, seed=8)
    monkeypatch.setattr(module, "EXACT_UP_TO", 3000)
    assert DescriptorIndex.build(archive).mode == "exact"
    monkeypatch.setattr(module, "EXACT_UP_TO", 2999)
    index = DescriptorIndex.build(archive)
    assert index.mode == "hnsw" and index.hnsw["ef_search"] <= module.AUTO_HNSW_EF
    # HNSW needing more than AUTO_HNSW_EF: the PQ scan is built too, the cheaper one kept
    monkeypatch.setattr(module, "AUTO_HNSW_EF", 16)
    index = DescriptorIndex.build(archive)
    assert index.mode in ("hnsw", "pq") and (index.hnsw or index.pq)["recall"] >= 0.99
    # ... unless HNSW falls short: on unclustered descriptors with a tiny search list it does
    monkeypatch.setattr(module, "HNSW_EF_LADDER", (16,))
    built = []  # the progress bars opened: one per faiss index filled over the whole archive

    def progress(**kw):
        built.append(kw["desc"])
        return tqdm(**kw, disable=True)

    index = DescriptorIndex.build(archive, progress=progress)
    assert index.mode == "pq" and index.pq["recall"] >= module.TARGET_RECALL
    assert built == ["index (hnsw)", "index (pq)"]
    # a probe over a sample that HNSW cannot serve spares the archive the HNSW build
    monkeypatch.setattr(module, "AUTO_PROBE", 1000)
    built.clear()
    probed = DescriptorIndex.build(archive, progress=progress)
    assert built == ["index (pq)"] and probed.pq == index.pq


# --- files -----------------------------------------------------------------------------------


@pytest.mark.parametrize("mode", ("exact", "pq", "hnsw"))
def test_save_load_round_trip(real_collection, tmp_path, mode):
    path, _ = real_collection
    collection = load_descriptor_collection(path)
    index = DescriptorIndex.build(collection, "euclidean", mode=mode)
    out = index.save(tmp_path / "archive.index")
    with pytest.raises(ParameterError, match="exists"):
        index.save(out)
    back = DescriptorIndex.load(out, load_descriptor_collection(path))
    assert (back.metric, back.mode, back.fingerprint) == ("euclidean", mode, index.fingerprint)
    assert (back.hnsw, back.pq) == (index.hnsw, index.pq)
    assert back.parameters == index.parameters and back.names == collection.names
    meta = DescriptorIndex.read_metadata(out)
    assert meta["count"] == len(collection) and meta["parameters"]["rings"] == 5
    queries = collection.matrices
    a, b = index.search(queries, 4), back.search(queries, 4)
    np.testing.assert_array_equal(a.indices, b.indices)
    np.testing.assert_array_equal(a.distances, b.distances)
    # no temporary file is left beside it
    assert sorted(p.name for p in tmp_path.iterdir()) == ["archive.index"]


def test_stale_or_mismatched_index_is_refused(real_collection, tmp_path):
    path, descriptors = real_collection
    collection = load_descriptor_collection(path)
    out = DescriptorIndex.build(collection).save(tmp_path / "a.index")

    def refused(source, match, **kw):
        with pytest.raises(StaleIndexError, match=match) as info:
            DescriptorIndex.load(out, source, **kw)
        assert "\n" not in str(info.value) and "edgelbp index build" in str(info.value)

    refused(collection, "bhattacharyya index, not euclidean", metric="euclidean")
    refused(descriptors[:-1], "indexes 13 descriptors, the archive holds 12")
    # the same models under other names
    renamed = [type(d)(**{**d.__dict__, "name": f"x{i}"}) for i, d in enumerate(descriptors)]
    other = tmp_path / "renamed.npz"
    save_descriptor_collection(other, renamed, parameters={"radius": "mixed"})
    refused(load_descriptor_collection(other), "other models")
    # the same names, one descriptor changed (a model described again)
    changed = list(descriptors)
    changed[0], changed[1] = (
        type(changed[0])(**{**changed[1].__dict__, "name": changed[0].name}),
        type(changed[1])(**{**changed[0].__dict__, "name": changed[1].name}),
    )
    save_descriptor_collection(other, changed, parameters={"radius": "mixed"}, force=True)
    refused(load_descriptor_collection(other), "other descriptors")
    # other parameters: the radius as recorded
    save_descriptor_collection(other, descriptors, parameters={"radius": "5%"}, force=True)
    refused(load_descriptor_collection(other), "radius='mixed'")
    # not an index at all
    with pytest.raises(StaleIndexError, match="not an edgelbp index"):
        DescriptorIndex.load(path, collection)


def test_queries_of_other_parameters_are_refused():
    index = DescriptorIndex.build(dirichlet(100, seed=9))
    with pytest.raises(IncompatibleDescriptorsError):
        index.search(dirichlet(2, seed=9, bins=12), 3)
    with pytest.raises(ParameterError, match="k must lie in 1..99"):
        index.search(dirichlet(2, seed=9), 100, exclude=0)


def test_emd_has_no_index_and_retrieval_uses_brute_force(real_collection):
    path, _ = real_collection
    collection = load_descriptor_collection(path)
    with pytest.raises(ParameterError, match="emd distance.*brute force"):
        DescriptorIndex.build(collection, "emd")
    query = collection.descriptors[0]
    order, dist, how = nearest(collection, query, 5, "emd", exclude=0)
    assert how.startswith("brute force") and "emd has no index" in how
    d = distance_matrix([query], metric="emd", others=list(collection.descriptors))[0]
    expected = [i for i in np.argsort(d, kind="stable") if i != 0][:5]
    assert order == expected and dist == [float(d[i]) for i in expected]


# --- the command line ------------------------------------------------------------------------


def edgelbp(*args: object, prelude: str = "") -> subprocess.CompletedProcess:
    code = prelude + "import sys; from edgelbp.cli import main; sys.exit(main(sys.argv[1:]))"
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]),
    }
    return subprocess.run(
        [sys.executable, "-c", code, *map(str, args)],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )


# Relief, so that the cow (no colours) is described too.
DESCRIBE = ("--radius", "4%", "--signal", "shape_index")


@pytest.fixture(scope="module")
def described(tmp_path_factory) -> Path:
    """`edgelbp describe` on PyMeshLab's sample meshes (real files)."""
    folder = tmp_path_factory.mktemp("cli")
    meshes = [SAMPLES / name for name in MESHES]
    proc = edgelbp("describe", *meshes, "-o", folder / "archive.npz", *DESCRIBE)
    assert proc.returncode == 0, proc.stderr
    return folder / "archive.npz"


def test_cli_build_then_retrieve_through_the_index(described, tmp_path):
    archive = tmp_path / "archive.npz"
    for suffix in (".npz", ".json", ".csv"):
        shutil.copy(described.with_suffix(suffix), archive.with_suffix(suffix))
    query = ("retrieve", archive, "--query", "cow", "-k", "3", "--format", "json")

    before = edgelbp(*query)
    assert before.returncode == 0, before.stderr
    assert "brute force over 4 models (no index" in before.stderr
    before_mesh = edgelbp("retrieve", archive, "--query", SAMPLES / "airplane.obj", "-k", "4")
    assert before_mesh.returncode == 0, before_mesh.stderr

    built = edgelbp("index", "build", archive, "-o", archive.with_suffix(".index"))
    assert built.returncode == 0, built.stderr
    assert "exact bhattacharyya index of 4 descriptors" in built.stdout
    again = edgelbp("index", "build", archive)  # the default output exists: refused
    assert again.returncode == 2 and "--force" in again.stderr

    after = edgelbp(*query)
    assert after.returncode == 0, after.stderr
    assert "edgelbp: note: retrieve: exact index" in after.stderr
    a, b = json.loads(before.stdout)["results"], json.loads(after.stdout)["results"]
    assert [r["name"] for r in a] == [r["name"] for r in b] and "cow" not in {r["name"] for r in a}
    np.testing.assert_allclose([r["distance"] for r in a], [r["distance"] for r in b], rtol=1e-12)

    # a mesh query, described on the fly, goes through the index too
    mesh = edgelbp("retrieve", archive, "--query", SAMPLES / "airplane.obj", "-k", "4")
    assert mesh.returncode == 0 and "exact index" in mesh.stderr
    assert mesh.stdout == before_mesh.stdout and len(mesh.stdout.splitlines()) == 6

    # another metric: the index does not serve it, brute force says why
    other = edgelbp(*query, "--metric", "euclidean")
    assert other.returncode == 0 and "brute force" in other.stderr
    assert "bhattacharyya index, not euclidean" in other.stderr
    emd = edgelbp(*query, "--metric", "emd")
    assert emd.returncode == 0 and "emd has no index" in emd.stderr
    refused = edgelbp("index", "build", archive, "-o", tmp_path / "emd.index", "--metric", "emd")
    assert refused.returncode == 2 and "brute force" in refused.stderr
    assert not (tmp_path / "emd.index").exists()


@pytest.mark.parametrize("flag", ("--pq", "--hnsw"))
def test_cli_approximate_index_is_calibrated_and_used(described, tmp_path, flag):
    archive = tmp_path / "archive.npz"
    for suffix in (".npz", ".json", ".csv"):
        shutil.copy(described.with_suffix(suffix), archive.with_suffix(suffix))
    query = ("retrieve", archive, "--query", "bone", "-k", "3", "--format", "json")
    before = edgelbp(*query)
    built = edgelbp("index", "build", archive, flag)
    assert built.returncode == 0, built.stderr
    assert f"{flag[2:]} bhattacharyya index of 4 descriptors" in built.stdout
    assert "recall@10 1.0 on held-out archive members" in built.stdout
    assert DescriptorIndex.read_metadata(default_index_path(archive))["mode"] == flag[2:]
    after = edgelbp(*query)
    assert after.returncode == 0 and f"retrieve: {flag[2:]} index" in after.stderr, after.stderr
    # 4 models: every one is a candidate, so the ranking is the brute-force one
    assert json.loads(after.stdout)["results"] == json.loads(before.stdout)["results"]


def test_cli_stale_index_is_refused(described, tmp_path):
    archive = tmp_path / "archive.npz"
    index = default_index_path(archive)
    proc = edgelbp("describe", *(SAMPLES / m for m in MESHES[:3]), "-o", archive, *DESCRIBE)
    assert proc.returncode == 0, proc.stderr
    # an index of the four-model archive beside a three-model archive of the same name
    assert edgelbp("index", "build", described, "-o", index).returncode == 0
    fallback = edgelbp("retrieve", archive, "--query", "bone", "-k", "2")
    assert not fallback.stderr.startswith("edgelbp: error"), fallback.stderr
    assert fallback.returncode == 0
    assert "brute force over 3 models" in fallback.stderr
    assert "indexes 4 descriptors, the archive holds 3" in fallback.stderr
    explicit = edgelbp("retrieve", archive, "--query", "bone", "-k", "2", "--index", index)
    err = explicit.stderr.strip().splitlines()
    assert explicit.returncode == 2 and len(err) == 1 and err[0].startswith("edgelbp: error:")
    assert "edgelbp index build" in err[0] and not explicit.stdout
    missing = edgelbp("retrieve", archive, "-q", "bone", "--index", tmp_path / "none.index")
    assert missing.returncode == 2 and "does not exist" in missing.stderr


NO_FAISS = "import sys; sys.modules['faiss'] = None\n"  # import faiss raises ImportError


def test_without_faiss_build_names_the_extra_and_retrieve_falls_back(described, tmp_path):
    archive = tmp_path / "archive.npz"
    for suffix in (".npz", ".json", ".csv"):
        shutil.copy(described.with_suffix(suffix), archive.with_suffix(suffix))
    build = edgelbp("index", "build", archive, prelude=NO_FAISS)
    err = build.stderr.strip().splitlines()
    assert build.returncode == 2 and len(err) == 1, build.stderr
    assert "pip install 'edgelbp[index]'" in err[0]
    assert not default_index_path(archive).exists()
    # an index built with faiss, read without it: brute force, saying why
    assert edgelbp("index", "build", archive).returncode == 0
    retrieve = edgelbp("retrieve", archive, "-q", "cow", "-k", "2", prelude=NO_FAISS)
    assert retrieve.returncode == 0, retrieve.stderr
    assert "brute force" in retrieve.stderr and "edgelbp[index]" in retrieve.stderr
    # and the library says the same
    code = NO_FAISS + textwrap.dedent(
        """
        import numpy as np
        from edgelbp.index import DescriptorIndex
        try:
            DescriptorIndex.build(np.full((3, 2, 4), 0.25))
        except ImportError as exc:
            print(exc)
        """
    )
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert "pip install 'edgelbp[index]'" in out.stdout, out.stderr
