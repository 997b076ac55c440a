"""Augmentation that keeps the canonical frame (fine2coarse.data.augment): invariants, seeding."""

import numpy as np
import pytest
import torch

from fine2coarse.data.augment import (
    Augmentation,
    apply_transform,
    augment_batch,
    draw_transform,
    mirror_x,
    rotation_y,
    shape_generator,
)


def box_samples(half=(0.3, 0.2, 0.1), n=2000, seed=0):
    """Surface samples of an axis-aligned box (on its faces) and volume samples inside it, float64."""
    rng = np.random.default_rng(seed)
    h = np.array(half)
    vol = rng.uniform(-1, 1, (n, 3)) * h
    surf = rng.uniform(-1, 1, (n, 3)) * h
    axis = rng.integers(0, 3, n)
    surf[np.arange(n), axis] = np.sign(rng.uniform(-1, 1, n)) * h[axis]
    return torch.from_numpy(surf), torch.from_numpy(vol)


def test_mirror_twice_is_identity_and_keeps_up_and_front():
    M = mirror_x()
    assert np.allclose(M @ M, np.eye(3))
    assert np.allclose(M @ [0, 1, 0], [0, 1, 0]) and np.allclose(M @ [0, 0, 1], [0, 0, 1])
    assert np.allclose(M @ [1, 0, 0], [-1, 0, 0])


def test_rotation_about_y_keeps_up_and_is_orthogonal():
    for theta in (-0.3, 0.0, 0.2, 1.0):
        R = rotation_y(theta)
        assert np.allclose(R @ R.T, np.eye(3)) and np.isclose(np.linalg.det(R), 1.0)
        assert np.allclose(R @ [0, 1, 0], [0, 1, 0])
        # the front +z turns by theta about y (towards +x for theta > 0)
        assert np.isclose(np.arccos((R @ [0, 0, 1])[2]), abs(theta))


def test_drawn_transforms_keep_the_up_axis_and_stay_in_range():
    aug = Augmentation(scale=0.25, mirror=0.5, rotate=10.0)
    flips = 0
    for i in range(200):
        A = draw_transform(aug, shape_generator(3, 1, i))
        up = A @ [0, 1, 0]
        assert abs(up[0]) < 1e-12 and abs(up[2]) < 1e-12  # y stays the up axis ...
        assert 1 / 1.25 - 1e-9 <= up[1] <= 1.25 + 1e-9    # ... scaled within the range
        # the horizontal part is a rotation by at most 10 degrees (times a mirror) times a scale
        H = A[np.ix_([0, 2], [0, 2])]
        flips += np.linalg.det(H) < 0
        front = A @ [0, 0, 1]
        angle = np.degrees(np.arctan2(front[0], front[2]))
        assert abs(angle) <= 10.0 + 1e-9
    assert 60 < flips < 140  # mirror probability 0.5


def test_identity_changes_nothing_and_inactive_augmentation_is_a_no_op():
    xs, xv = box_samples()
    ys, yv = apply_transform(np.eye(3), xs, xv)
    assert torch.allclose(ys, xs) and torch.allclose(yv, xv)
    b = xs[None].float(), xv[None].float()
    out = augment_batch(Augmentation(), *b, seed=0, epoch=0, indices=[0])
    assert out[0] is b[0] and out[1] is b[1]


def test_volume_points_stay_inside_and_the_frame_is_renormalised():
    xs, xv = box_samples()
    aug = Augmentation(scale=0.3, mirror=1.0, rotate=15.0)
    A = draw_transform(aug, shape_generator(0, 2, 5))
    ys, yv = apply_transform(A, xs, xv)
    # inside test against the moved box: invert the (re-normalised) map on the box's own frame
    both0 = torch.cat([xs, xv]).numpy()
    both1 = torch.cat([ys, yv]).numpy()
    # the map is affine: recover it by least squares and check it is A up to scale and shift
    X = np.hstack([both0, np.ones((len(both0), 1))])
    T, *_ = np.linalg.lstsq(X, both1, rcond=None)
    L = T[:3].T
    k = np.cbrt(np.linalg.det(L) / np.linalg.det(A))
    assert np.allclose(L, k * A, atol=1e-9)
    # so every volume point maps back into the box, and the joint bounding box keeps its centre and diagonal
    back = np.linalg.solve(L, (yv.numpy() - T[3]).T).T
    assert np.all(np.abs(back) <= np.array([0.3, 0.2, 0.1]) + 1e-9)
    lo0, hi0, lo1, hi1 = both0.min(0), both0.max(0), both1.min(0), both1.max(0)
    assert np.allclose((lo0 + hi0) / 2, (lo1 + hi1) / 2, atol=1e-12)
    assert np.isclose(np.linalg.norm(hi0 - lo0), np.linalg.norm(hi1 - lo1))


def test_batch_augmentation_is_seeded_per_shape_and_epoch():
    xs, xv = box_samples()
    batch = torch.stack([xs, xs * 0.9]).float(), torch.stack([xv, xv * 0.9]).float()
    aug = Augmentation(scale=0.2, mirror=0.5, rotate=10.0)
    a = augment_batch(aug, *batch, seed=1, epoch=4, indices=[7, 9])
    b = augment_batch(aug, *batch, seed=1, epoch=4, indices=[7, 9])
    c = augment_batch(aug, *batch, seed=1, epoch=5, indices=[7, 9])
    assert torch.equal(a[0], b[0]) and torch.equal(a[1], b[1])
    assert not torch.allclose(a[0], c[0])
    # a shape's augmentation does not depend on its batch mates
    alone = augment_batch(aug, batch[0][1:], batch[1][1:], seed=1, epoch=4, indices=[9])
    assert torch.allclose(alone[0][0], a[0][1], atol=1e-6)


def test_bad_ranges_name_the_key():
    with pytest.raises(ValueError, match="augment_mirror"):
        Augmentation(mirror=1.5)
    with pytest.raises(ValueError, match="augment_rotate"):
        Augmentation(rotate=-1)
