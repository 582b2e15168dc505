"""The Numba topology pass against the numpy formulation it replaced, field by field.

``_reference`` is the numpy implementation edgelbp used up to commit 3b3707a (np.unique, stable
argsorts, np.cross and np.bincount); every array of :func:`edgelbp.mesh.topology` must equal it
exactly (dtype, shape and every bit), on PyMeshLab's sample meshes and on hand-made meshes with
boundaries, non-manifold edges, duplicate and degenerate faces.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pymeshlab
import pytest

from edgelbp import synthetic
from edgelbp.mesh import mean_edge_length, topology, validate_mesh, vertex_normals

SAMPLES = Path(pymeshlab.__file__).parent / "tests" / "sample_meshes"


def _ref_csr(keys, values, n):
    order = np.argsort(keys, kind="stable")
    ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(keys, minlength=n), out=ptr[1:])
    return ptr, np.ascontiguousarray(values[order], dtype=np.int32)


def _ref_clean(f):
    ok = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0])
    f = f[ok]
    if f.shape[0] == 0:
        return f.reshape(0, 3)
    _, first = np.unique(np.sort(f, axis=1), axis=0, return_index=True)
    return f[np.sort(first)]


def _ref_normals(v, f):
    n = v.shape[0]
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    idx = f.ravel()
    out = np.empty((n, 3))
    for c in range(3):
        out[:, c] = np.bincount(idx, weights=np.repeat(fn[:, c], 3), minlength=n)
    length = np.linalg.norm(out, axis=1)
    scale = np.repeat(np.linalg.norm(fn, axis=1), 3)
    ref = np.bincount(idx, weights=scale, minlength=n)
    good = length > 1e-12 * np.maximum(ref, np.finfo(float).tiny)
    out[good] /= length[good, None]
    out[~good] = 0.0
    return out


def _reference(vertices, faces) -> dict:
    v, f = validate_mesh(vertices, faces)
    f = _ref_clean(f)
    n, m = v.shape[0], f.shape[0]
    half = f[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    lo = half.min(axis=1)
    hi = half.max(axis=1)
    uniq, inverse = np.unique(lo * n + hi, return_inverse=True)
    edges = np.stack([uniq // n, uniq % n], axis=1).astype(np.int32)
    n_edges = edges.shape[0]
    face_of_half = np.repeat(np.arange(m, dtype=np.int32), 3)
    ef_ptr, ef_idx = _ref_csr(inverse.ravel(), face_of_half, n_edges)
    count = np.diff(ef_ptr)
    first = ef_idx[ef_ptr[:-1]]
    second = ef_idx[np.minimum(ef_ptr[:-1] + 1, len(ef_idx) - 1)]
    he_edge = inverse.ravel()
    other = np.where(first[he_edge] == face_of_half, second[he_edge], first[he_edge])
    face_neighbors = np.where(
        count[he_edge] == 2, other, np.where(count[he_edge] == 1, -1, -2)
    ).astype(np.int32)
    vf_ptr, vf_idx = _ref_csr(f.ravel(), face_of_half, n)
    ve_ptr, ve_idx = _ref_csr(
        edges.ravel().astype(np.int64), np.repeat(np.arange(n_edges, dtype=np.int32), 2), n
    )
    return dict(
        vertices=v,
        faces=np.ascontiguousarray(f, dtype=np.int32),
        edges=edges,
        face_edges=inverse.reshape(m, 3).astype(np.int32),
        edge_face_ptr=ef_ptr,
        edge_face_idx=ef_idx,
        face_neighbors=face_neighbors.reshape(m, 3),
        vertex_face_ptr=vf_ptr,
        vertex_face_idx=vf_idx,
        vertex_edge_ptr=ve_ptr,
        vertex_edge_idx=ve_idx,
        boundary_edges=count == 1,
        nonmanifold_edges=count > 2,
        normals=_ref_normals(v, f),
        referenced=np.diff(vf_ptr) > 0,
    )


def _assert_same(vertices, faces):
    got = topology(vertices, faces)
    want = _reference(vertices, faces)
    fields = [fl.name for fl in dataclasses.fields(got)]
    assert sorted(fields) == sorted(want)
    for name in fields:
        a, b = getattr(got, name), want[name]
        assert a.dtype == b.dtype and a.shape == b.shape, name
        # Bitwise, so that -0.0 against 0.0 or a last-bit difference in a normal fails too.
        assert a.tobytes() == b.tobytes(), name
    return got


def _load(name):
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(SAMPLES / name))
    m = ms.current_mesh()
    return m.vertex_matrix(), m.face_matrix()


@pytest.mark.parametrize(
    "name",
    ["bunny.obj", "cow.obj", "airplane.obj", "bone.ply", "cube.obj", "rangemaps/face000.ply"],
)
def test_sample_meshes_match_numpy(name):
    v, f = _load(name)
    _assert_same(v, f)


def test_pymeshlab_sphere_matches_numpy():
    ms = pymeshlab.MeshSet()
    ms.create_sphere(subdiv=4)
    m = ms.current_mesh()
    _assert_same(m.vertex_matrix(), m.face_matrix())


def test_shuffled_torus_with_boundary_matches_numpy():
    v, f = synthetic.torus(3.0, 1.0, 40, 16)
    rng = np.random.default_rng(3)
    perm = rng.permutation(len(v))
    f = np.argsort(perm)[f]
    v = v[perm]
    # Drop the faces around three vertices (holes: a boundary, and vertices no face references)
    # and shuffle the face order.
    f = f[~np.isin(f, [0, 100, 200]).any(axis=1)]
    f = f[rng.permutation(len(f))]
    topo = _assert_same(v, f)
    assert topo.boundary_edges.any() and not topo.referenced.all()


def test_nonmanifold_duplicate_and_degenerate_faces_match_numpy():
    # Three triangles on edge (0, 1) (non-manifold), a flipped duplicate of face 0, faces that
    # repeat an index, an exact repeat, and a vertex no face uses.
    v = np.array(
        [[0, 0, 0], [1, 0, 0], [0.5, 1, 0], [0.5, -1, 0], [0.5, 0, 1], [2, 2, 2], [1, 1, 0]],
        dtype=float,
    )
    f = np.array(
        [[0, 1, 2], [1, 0, 3], [0, 1, 4], [2, 1, 0], [0, 0, 1], [1, 2, 2], [0, 1, 2], [1, 6, 2]]
    )
    topo = _assert_same(v, f)
    assert topo.n_faces == 4 and topo.nonmanifold_edges.sum() == 1
    assert not topo.referenced[5]
    assert (topo.face_neighbors == -2).sum() == 3


def test_opposite_faces_cancel_to_zero_normal():
    # Two copies of a triangle with opposite orientation are one face after cleaning; a thin
    # double cover (two faces over the same vertices order-shifted) keeps zero-normal vertices.
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], dtype=float)
    f = np.array([[0, 1, 2], [2, 1, 0], [1, 3, 2], [1, 2, 3]])
    _assert_same(v, f)
    assert np.array_equal(
        vertex_normals(v, f).tobytes(), _ref_normals(*validate_mesh(v, f)).tobytes()
    )


def test_random_meshes_match_numpy():
    rng = np.random.default_rng(7)
    for _ in range(20):
        n = int(rng.integers(4, 40))
        v = rng.standard_normal((n, 3))
        f = rng.integers(0, n, (int(rng.integers(1, 80)), 3))
        if not ((f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])).any():
            continue
        _assert_same(v, f)


def test_mean_edge_length_matches_numpy():
    v, f = _load("bunny.obj")
    f2 = _ref_clean(validate_mesh(v, f)[1])
    half = f2[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    e = np.unique(np.sort(half, axis=1), axis=0)
    want = float(np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1).mean())
    assert mean_edge_length(v, f) == want
