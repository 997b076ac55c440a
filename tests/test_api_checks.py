"""The public entries of geometry, schedules, merge and metrics check their arguments: a ValueError naming the
argument, its shape and the expected one; NaN/inf, non-positive half sizes and zero quaternions refused; numpy
accepted. The unchecked fast paths the training loop uses give the same numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from fine2coarse import geometry, metrics, schedules
from fine2coarse.cuboids import CuboidSet
from fine2coarse.merge import merge_cuboids


def cuboids(B=2, M=3, dtype=torch.float64):
    g = torch.Generator().manual_seed(0)
    r = torch.randn(B, M, 4, generator=g, dtype=dtype)
    t = torch.randn(B, M, 3, generator=g, dtype=dtype) * 0.2
    s = torch.rand(B, M, 3, generator=g, dtype=dtype) * 0.2 + 0.05
    return r, t, s


BAD_CUBOIDS = [
    ("rotation shape", lambda r, t, s: (r[..., :3], t, s), "rotation has shape (2, 3, 3), expected (B, M, 4)"),
    ("translation M", lambda r, t, s: (r, t[:, :2], s),
     "translation has shape (2, 2, 3), expected (B, M, 3) with B=2, M=3"),
    ("half_size B", lambda r, t, s: (r, t, s[:1]), "half_size has shape (1, 3, 3), expected (B, M, 3) with B=2, M=3"),
    ("nan translation", lambda r, t, s: (r, t.clone().index_fill_(1, torch.tensor([0]), math.nan), s),
     "translation holds NaN"),
    ("inf half_size", lambda r, t, s: (r, t, s.clone().index_fill_(1, torch.tensor([1]), math.inf)),
     "half_size holds NaN"),
    ("zero half_size", lambda r, t, s: (r, t, s.clone().index_fill_(1, torch.tensor([1]), 0.0)),
     "half_size has values <= 0"),
    ("negative half_size", lambda r, t, s: (r, t, -s), "half_size has values <= 0"),
    ("zero quaternion", lambda r, t, s: (r.clone().index_fill_(1, torch.tensor([2]), 0.0), t, s), "zero quaternion"),
    ("integer dtype", lambda r, t, s: (r, t, s.long()), "half_size has dtype torch.int64, expected floating point"),
    ("a list", lambda r, t, s: (r, t, s.tolist()), "half_size is a list, expected a torch tensor or a numpy array"),
]


@pytest.mark.parametrize("edit, message", [c[1:] for c in BAD_CUBOIDS], ids=[c[0] for c in BAD_CUBOIDS])
def test_geometry_entries_refuse_bad_cuboids(edit, message):
    r, t, s = edit(*cuboids())
    pts = torch.zeros(2, 5, 3, dtype=torch.float64)
    for call in (lambda: geometry.point_cuboid_distance(pts, r, t, s), lambda: geometry.sample_surface(r, t, s, 4),
                 lambda: geometry.sample_volume(r, t, s, 4)):
        with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
            call()


def test_point_cuboid_distance_refuses_bad_points_and_accepts_numpy():
    r, t, s = cuboids()
    with pytest.raises(ValueError, match=r"points has shape \(2, 5\), expected \(B, N, 3\)"):
        geometry.point_cuboid_distance(torch.zeros(2, 5), r, t, s)
    with pytest.raises(ValueError, match=r"rotation has shape \(2, 3, 4\), expected \(B, M, 4\) with B=3"):
        geometry.point_cuboid_distance(torch.zeros(3, 5, 3, dtype=torch.float64), r, t, s)
    with pytest.raises(ValueError, match="points holds NaN"):
        geometry.point_cuboid_distance(torch.full((2, 5, 3), math.nan, dtype=torch.float64), r, t, s)
    with pytest.raises(ValueError, match="J = 0"):
        geometry.sample_surface(r, t, s, 0)
    pts = torch.rand(2, 5, 3, dtype=torch.float64)
    d = geometry.point_cuboid_distance(pts.numpy(), r.numpy(), t.numpy(), s.numpy())
    assert torch.equal(d, geometry._point_cuboid_distance(pts, r, t, s))


def test_checked_and_fast_paths_agree_bit_for_bit():
    r, t, s = cuboids()
    pts = torch.rand(2, 7, 3, dtype=torch.float64)
    for solid in (False, True):
        assert torch.equal(geometry.point_cuboid_distance(pts, r, t, s, solid),
                           geometry._point_cuboid_distance(pts, r, t, s, solid))
    a = geometry.sample_surface(r, t, s, 9, generator=torch.Generator().manual_seed(1))
    b = geometry._sample_surface(r, t, s, 9, generator=torch.Generator().manual_seed(1))
    assert torch.equal(a, b)
    a = geometry.sample_volume(r, t, s, 9, generator=torch.Generator().manual_seed(1))
    b = geometry._sample_volume(r, t, s, 9, generator=torch.Generator().manual_seed(1))
    assert torch.equal(a, b)


def test_schedules_refuse_non_finite_values():
    with pytest.raises(ValueError, match="Gamma must be finite"):
        schedules.integer_count(float("nan"), 7, 128)  # was -9223372036854775808
    with pytest.raises(ValueError, match="Gamma must be finite"):
        schedules.integer_count(np.array([3.0, np.inf]), 1)
    with pytest.raises(ValueError, match="kappa_min must be a finite number"):
        schedules.integer_count(5.0, float("nan"))
    with pytest.raises(ValueError, match="kappa_max must be a finite number"):
        schedules.target_count(0.5, "linear", float("inf"), 7)
    with pytest.raises(ValueError, match="phi must lie in"):
        schedules.target_count(float("nan"))
    with pytest.raises(ValueError, match="phi must be a finite number"):
        schedules.schedule_progress(float("nan"), 0.5)
    with pytest.raises(ValueError, match="span"):
        schedules.schedule_progress(0.5, float("nan"))
    assert schedules.integer_count(42.44, 7, 128) == 42


def _set(half_size=None, rotation=None, translation=None):
    M = 2
    return CuboidSet(np.tile([1.0, 0, 0, 0], (M, 1)) if rotation is None else rotation,
                     np.array([[0.0, 0, 0], [0.3, 0, 0]]) if translation is None else translation,
                     np.full((M, 3), 0.1) if half_size is None else half_size, np.ones(M), np.arange(M))


def test_merge_refuses_non_finite_settings_and_bad_cuboids():
    with pytest.raises(ValueError, match="threshold = nan"):
        merge_cuboids(_set(), float("nan"), 0.01)
    with pytest.raises(ValueError, match="eps_size = inf"):
        merge_cuboids(_set(), 1.2, float("inf"))
    with pytest.raises(ValueError, match="negative half_size"):
        merge_cuboids(_set(half_size=np.array([[0.1, 0.1, 0.1], [0.1, -0.1, 0.1]])), 1.2, 0.01)
    with pytest.raises(ValueError, match="zero quaternion"):
        merge_cuboids(_set(rotation=np.array([[1.0, 0, 0, 0], [0.0, 0, 0, 0]])), 1.2, 0.01)
    with pytest.raises(ValueError, match="non-finite"):
        merge_cuboids(_set(translation=np.array([[0.0, 0, 0], [np.nan, 0, 0]])), 1.2, 0.01)
    with pytest.raises(ValueError, match="expected a CuboidSet"):
        merge_cuboids([1, 2], 1.2, 0.01)


def test_metrics_refuse_bad_points_and_cuboids():
    a = np.random.default_rng(0).random((50, 3))
    with pytest.raises(ValueError, match=r"b has shape \(50, 6\), expected \(N, 3\)"):
        metrics.chamfer_distance(a, np.zeros((50, 6)))  # was silently reshaped to (100, 3)
    with pytest.raises(ValueError, match="a holds NaN"):
        metrics.chamfer_distance(np.full((5, 3), np.nan), a)
    with pytest.raises(ValueError, match="surface_points holds NaN"):
        metrics.sample_ground_truth(np.full((5000, 3), np.inf))
    with pytest.raises(ValueError, match="translation holds NaN"):
        metrics.sample_cuboid_surfaces(_set(translation=np.array([[0.0, 0, 0], [np.nan, 0, 0]])))
    with pytest.raises(ValueError, match="negative half_size"):
        metrics.grid_occupancy(_set(half_size=np.array([[0.1, 0.1, 0.1], [0.1, -0.1, 0.1]])))
    with pytest.raises(ValueError, match="zero quaternion"):
        metrics.cuboid_occupancy(_set(rotation=np.zeros((2, 4))), a)
    with pytest.raises(ValueError, match=r"points has shape \(50,\), expected \(N, 3\)"):
        metrics.cuboid_occupancy(_set(), np.zeros(50))
    with pytest.raises(ValueError, match="occupancy has dtype float64"):
        metrics.cuboid_iou(_set(), np.zeros(128 ** 3))
    with pytest.raises(ValueError, match="expected a CuboidSet"):
        metrics.shape_metrics("boxes", {"surface_points": a})
    # torch tensors are accepted where arrays are
    assert metrics.chamfer_distance(torch.as_tensor(a), a) == 0.0
