"""Normalisation (unit bounding-box diagonal, centred, up axis) and cleaning of messy meshes."""

import numpy as np
import pytest
import trimesh

from fine2coarse import grid
from fine2coarse.data.normalize import (
    apply_normalization,
    clean_mesh,
    invert_normalization,
    normalization,
    normalize_vertices,
    up_rotation,
)


def test_unit_diagonal_centred_and_invertible():
    rng = np.random.default_rng(0)
    V = rng.normal(size=(200, 3)) * [3.0, 0.5, 7.0] + [100.0, -20.0, 5.0]
    Vn, center, scale, R = normalize_vertices(V)
    lo, hi = Vn.min(0), Vn.max(0)
    np.testing.assert_allclose((lo + hi) / 2, 0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(hi - lo), 1.0, rtol=1e-12)
    assert np.all(np.abs(Vn) <= grid.EXTENT + 1e-12)  # inside the evaluation grid's cube
    np.testing.assert_allclose(Vn, (V - center) / scale)  # the dataset contract for up = y
    np.testing.assert_allclose(invert_normalization(Vn, center, scale, R), V, atol=1e-9)


def test_z_up_becomes_y_up():
    tall_z = trimesh.creation.box((0.4, 0.6, 2.0)).vertices + [0, 0, 1.0]  # standing on z = 0
    Vn, center, scale, R = normalize_vertices(tall_z, up="z")
    ext = Vn.max(0) - Vn.min(0)
    assert ext[1] == pytest.approx(2.0 / scale) and ext.argmax() == 1
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-15)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(R @ [0, 0, 1], [0, 1, 0])  # z-up -> y-up
    np.testing.assert_allclose(invert_normalization(Vn, center, scale, R), tall_z, atol=1e-12)
    np.testing.assert_allclose(apply_normalization(tall_z, center, scale, R), Vn)
    with pytest.raises(ValueError, match="up axis 'x': expected one of"):
        up_rotation("x")


def test_zero_extent_is_an_error():
    with pytest.raises(ValueError, match="diagonal 0.0"):
        normalization(np.ones((5, 3)))


def test_clean_messy_mesh_keeps_labels_aligned():
    box = trimesh.creation.box((1, 1, 1))
    V, F = box.vertices.copy(), box.faces.copy()
    labels = np.arange(12, dtype=np.int16)
    # duplicate vertices (a second copy of every vertex used by faces 6..11)
    V2 = np.vstack([V, V])
    F2 = F.copy()
    F2[6:] += len(V)
    # flipped faces, a duplicated face (both windings), degenerate faces, an out-of-range face
    F2[1] = F2[1, ::-1]
    F2[7] = F2[7, ::-1]
    extra_F = np.array([F2[3], F2[3, ::-1], [0, 0, 1], [0, 1, 99]])
    V3 = np.vstack([V2, [[0.5, 0.5, 0.5]]])  # an unused vertex
    F3 = np.vstack([F2, extra_F])
    L3 = np.r_[labels, [3, 3, 20, 21]].astype(np.int16)
    Vc, Fc, Lc = clean_mesh(V3, F3, L3)
    assert Vc.shape == (8, 3) and Fc.shape == (12, 3)
    np.testing.assert_array_equal(Lc, labels)  # the original faces, in order, with their labels
    m = trimesh.Trimesh(Vc, Fc, process=False)
    assert m.is_watertight and m.is_winding_consistent and m.volume == pytest.approx(1.0)
    # every kept face has the same vertex set as the original face of its label
    np.testing.assert_array_equal(np.sort(Vc[Fc].sum(1), axis=1), np.sort(V[F].sum(1), axis=1))


def test_clean_inverted_closed_mesh_gets_outward_normals():
    box = trimesh.creation.box((1, 2, 3))
    Vc, Fc, _ = clean_mesh(box.vertices, box.faces[:, ::-1])
    assert trimesh.Trimesh(Vc, Fc, process=False).volume == pytest.approx(6.0)


def test_clean_zero_area_sliver_removed():
    V = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0.0]])
    F = np.array([[0, 1, 2], [0, 1, 3]])
    Vc, Fc, _ = clean_mesh(V, F)
    assert len(Fc) == 1


def _moebius(n=24):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    V = []
    for s in (-0.2, 0.2):
        V.append(np.stack([(1 + s * np.cos(t / 2)) * np.cos(t), (1 + s * np.cos(t / 2)) * np.sin(t),
                           s * np.sin(t / 2)], 1))
    V = np.vstack(V)
    F = []
    for i in range(n):
        j = (i + 1) % n
        a, b, c, d = i, j, i + n, j + n
        if j == 0:  # the half twist: the strip's two rims swap
            b, d = d, b
        F += [[a, b, c], [b, d, c]]
    return V, np.array(F)


@pytest.mark.parametrize("case", ["pieces", "sheet", "moebius", "consistent"])
def test_consistent_winding_gives_trimesh_fix_winding_faces(case):
    from fine2coarse.data.normalize import consistent_winding

    rng = np.random.default_rng(7)
    if case == "moebius":  # cannot be wound consistently: the walk's order decides, as in trimesh
        V, F = _moebius()
        pieces = [(V, F)]
    else:
        pieces = [(trimesh.creation.icosphere(3).vertices, trimesh.creation.icosphere(3).faces),
                  (trimesh.creation.box().vertices + 3, trimesh.creation.box().faces),
                  (trimesh.creation.cylinder(0.3, 1.0, sections=12).vertices - 3,
                   trimesh.creation.cylinder(0.3, 1.0, sections=12).faces)]
        if case == "sheet":  # open: a grid of quads
            g = np.stack(np.meshgrid(np.arange(12.0), np.arange(9.0), indexing="ij"), -1).reshape(-1, 2)
            Vs = np.c_[g, np.sin(g[:, 0])]
            idx = np.arange(12 * 9).reshape(12, 9)
            a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel()
            pieces.append((Vs, np.r_[np.c_[a, b, c], np.c_[b, d, c]]))
    V = np.vstack([p[0] for p in pieces])
    offsets = np.cumsum([0] + [len(p[0]) for p in pieces])[:-1]
    F = np.vstack([p[1] + o for p, o in zip(pieces, offsets)])
    F = F[rng.permutation(len(F))]
    if case != "consistent":
        flip = rng.random(len(F)) < 0.3
        F[flip] = F[flip][:, ::-1]
    ref = trimesh.Trimesh(V, F, process=False)
    trimesh.repair.fix_winding(ref)
    got = consistent_winding(trimesh.Trimesh(V, F, process=False))
    np.testing.assert_array_equal(got, ref.faces)
    if case in ("pieces", "sheet"):
        assert trimesh.Trimesh(V, got, process=False).is_winding_consistent
