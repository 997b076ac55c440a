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
