"""The reconstruction metrics against float64 brute force, exact values and Monte-Carlo estimates."""

import numpy as np
import pytest
import torch
from common import aabbs

from fine2coarse import grid
from fine2coarse.cuboids import CuboidSet
from fine2coarse.geometry import point_cuboid_distance, quaternion_to_matrix
from fine2coarse.metrics import (
    chamfer_distance,
    cuboid_chamfer,
    cuboid_iou,
    cuboid_occupancy,
    grid_occupancy,
    iou,
    sample_cuboid_surfaces,
    shape_metrics,
    shape_seed,
)


def random_set(seed, M=6):
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(M, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return CuboidSet(q, rng.uniform(-0.25, 0.25, (M, 3)), rng.uniform(0.03, 0.15, (M, 3)), np.ones(M), np.arange(M))


def inside_numpy(points, cs):
    """Independent float64 inside test: |R^T (x - t)| <= s for any cuboid."""
    R = quaternion_to_matrix(torch.as_tensor(cs.rotation)).numpy()  # (M, 3, 3)
    local = np.einsum("mji,nmj->nmi", R, points[:, None, :] - cs.translation[None])
    return (np.abs(local) <= cs.half_size[None]).all(-1).any(-1)


def exact_union_volume_and_intersection(lo_a, hi_a, lo_b, hi_b):
    """Exact |A|, |B|, |A ∩ B| of two unions of axis-aligned boxes by coordinate compression."""
    lo_a, hi_a, lo_b, hi_b = map(np.asarray, (lo_a, hi_a, lo_b, hi_b))
    axes = [np.unique(np.concatenate([lo_a[:, k], hi_a[:, k], lo_b[:, k], hi_b[:, k]])) for k in range(3)]
    mids = [(a[:-1] + a[1:]) / 2 for a in axes]
    widths = [np.diff(a) for a in axes]
    c = np.stack(np.meshgrid(*mids, indexing="ij"), -1).reshape(-1, 3)
    w = np.prod(np.stack(np.meshgrid(*widths, indexing="ij"), -1).reshape(-1, 3), -1)
    in_a = ((c[:, None] >= lo_a[None]) & (c[:, None] <= hi_a[None])).all(-1).any(-1)
    in_b = ((c[:, None] >= lo_b[None]) & (c[:, None] <= hi_b[None])).all(-1).any(-1)
    return w[in_a].sum(), w[in_b].sum(), w[in_a & in_b].sum()


# -------------------------------------------------------------------------------------------------
# Chamfer distance
def test_chamfer_matches_brute_force_in_all_variants():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(300, 3)), rng.normal(size=(200, 3)) + 0.3
    d = np.linalg.norm(a[:, None] - b[None], axis=-1)
    ab, ba = d.min(1), d.min(0)
    assert chamfer_distance(a, b) == pytest.approx((ab.mean() + ba.mean()) / 2, rel=1e-12)
    assert chamfer_distance(a, b, reduction="sum") == pytest.approx(ab.mean() + ba.mean(), rel=1e-12)
    assert chamfer_distance(a, b, squared=True) == pytest.approx(((ab**2).mean() + (ba**2).mean()) / 2, rel=1e-12)
    assert chamfer_distance(a, b) == pytest.approx(chamfer_distance(b, a), rel=1e-12)
    with pytest.raises(ValueError, match="reduction"):
        chamfer_distance(a, b, reduction="max")


def test_cuboid_samples_lie_on_the_surfaces_area_proportionally():
    cs = aabbs([[-0.3, -0.1, -0.1], [0.1, -0.1, -0.1]], [[-0.1, 0.1, 0.1], [0.5, 0.3, 0.3]])
    pts = sample_cuboid_surfaces(cs, 2048, seed=0)
    assert pts.shape == (2048, 3)
    d = point_cuboid_distance(torch.as_tensor(pts)[None], *cs.tensors())[0].min(-1).values
    assert float(d.max()) < 1e-12
    # areas 6·0.2² and 6·0.4²: 1 : 4, so 409.6 and 1638.4 points (stratified: within one point)
    first = (pts[:, 0] < 0).sum()  # the first cube lies at x < -0.1 < 0 < the second
    assert abs(first - 2048 / 5) <= 1


def test_chamfer_of_identical_sets_is_at_the_sampling_floor():
    cs = random_set(1)
    dense = sample_cuboid_surfaces(cs, 200_000, seed=7)
    cd = cuboid_chamfer(cs, dense, seed=0)
    # two independent uniform samples of n points on area A: nearest-neighbour distances ~ sqrt(A / n)
    a, b, c = cs.half_size.T
    area = 8 * (a * b + b * c + c * a).sum()
    floor = np.sqrt(area / 2048)
    assert 0.3 * floor < cd < 0.7 * floor
    assert cuboid_chamfer(cs, dense, seed=0) == cd  # seeded
    assert cuboid_chamfer(cs, dense, seed=1) != cd


def test_chamfer_of_a_shifted_set_is_close_to_the_shift():
    # A thin plate shifted along its normal: every nearest neighbour is about the shift away.
    plate = aabbs([[-0.3, -0.3, -1e-4]], [[0.3, 0.3, 1e-4]])
    gt = sample_cuboid_surfaces(plate, 100_000, seed=3)
    floor = cuboid_chamfer(plate, gt, seed=0)
    for shift in (0.05, 0.1):
        moved = CuboidSet(plate.rotation, plate.translation + [0, 0, shift], plate.half_size, [1], [0])
        cd = cuboid_chamfer(moved, gt, seed=0)
        assert abs(cd - shift) < 0.05 * shift + floor
        assert cuboid_chamfer(moved, gt, seed=0, squared=True) == pytest.approx(shift**2, rel=0.15)
        assert cuboid_chamfer(moved, gt, seed=0, reduction="sum") == pytest.approx(2 * cd, rel=1e-12)
    # Any rigid shift by δ moves every point by δ: CD <= δ + the floor.
    cs = random_set(2)
    gt = sample_cuboid_surfaces(cs, 100_000, seed=4)
    delta = np.array([0.03, -0.04, 0.0])
    moved = CuboidSet(cs.rotation, cs.translation + delta, cs.half_size, cs.existence, cs.index)
    assert cuboid_chamfer(moved, gt, seed=0) < np.linalg.norm(delta) + cuboid_chamfer(cs, gt, seed=0)


def test_chamfer_needs_enough_ground_truth_points():
    with pytest.raises(ValueError, match="at least 2048"):
        cuboid_chamfer(random_set(0), np.zeros((100, 3)))


# -------------------------------------------------------------------------------------------------
# IoU
def test_iou_is_exact_for_boxes_on_cell_boundaries():
    # faces at k / 128 - 0.5: the cell centres inside count the volume exactly
    res = grid.RESOLUTION
    rng = np.random.default_rng(0)
    k_lo = rng.integers(0, 90, (4, 3))
    k_hi = k_lo + rng.integers(5, 38, (4, 3))
    lo, hi = k_lo / res - 0.5, k_hi / res - 0.5
    pred, gt = aabbs(lo[:2], hi[:2]), aabbs(lo[2:], hi[2:])
    va, vb, vab = exact_union_volume_and_intersection(lo[:2], hi[:2], lo[2:], hi[2:])
    gt_occ = grid.pack(grid_occupancy(gt))
    assert grid_occupancy(gt).sum() == pytest.approx(vb * res**3, abs=1e-6)
    assert cuboid_iou(pred, gt_occ) == pytest.approx(vab / (va + vb - vab), abs=1e-12)
    assert vab > 0  # the configuration overlaps (seeded)


def test_iou_of_general_axis_aligned_boxes_is_close_to_the_exact_value():
    rng = np.random.default_rng(5)
    lo = rng.uniform(-0.45, 0.1, (6, 3))
    hi = lo + rng.uniform(0.1, 0.35, (6, 3))
    va, vb, vab = exact_union_volume_and_intersection(lo[:3], hi[:3], lo[3:], hi[3:])
    got = cuboid_iou(aabbs(lo[:3], hi[:3]), grid.pack(grid_occupancy(aabbs(lo[3:], hi[3:]))))
    assert got == pytest.approx(vab / (va + vb - vab), abs=0.01)


def test_iou_of_rotated_boxes_agrees_with_monte_carlo():
    pred, gt_set = random_set(10), random_set(11)
    gt_set.translation = pred.translation + 0.05  # overlap a good deal
    got = cuboid_iou(pred, grid.pack(grid_occupancy(gt_set)))
    pts = np.random.default_rng(0).uniform(-0.5, 0.5, (400_000, 3))
    a, b = inside_numpy(pts, pred), inside_numpy(pts, gt_set)
    mc = (a & b).sum() / (a | b).sum()
    sigma = np.sqrt(mc * (1 - mc) / (a | b).sum())
    assert 0.1 < mc < 0.9
    assert abs(got - mc) < 4 * sigma + 0.01  # Monte-Carlo noise + grid discretisation


def test_grid_occupancy_equals_testing_every_cell():
    cs = random_set(4, M=5)
    for res in (16, 37):
        pts = grid.grid_points(res, dtype=np.float64)
        np.testing.assert_array_equal(grid_occupancy(cs, res), inside_numpy(pts, cs))
        np.testing.assert_array_equal(grid_occupancy(cs, res), cuboid_occupancy(cs, pts, chunk=5000))


def test_grid_occupancy_of_boxes_leaving_the_cube_is_clipped():
    cs = aabbs([[0.3, -0.9, -0.2]], [[1.2, 0.9, 0.2]])
    occ = grid_occupancy(cs, 32)
    np.testing.assert_array_equal(occ, inside_numpy(grid.grid_points(32, dtype=np.float64), cs))
    assert occ.any()


def test_iou_edge_cases():
    assert iou(np.zeros(8, bool), np.zeros(8, bool)) == 1.0
    assert iou(np.ones(8, bool), np.zeros(8, bool)) == 0.0
    with pytest.raises(ValueError, match="different sizes"):
        iou(np.zeros(8, bool), np.zeros(9, bool))


def test_shape_metrics_and_seeds():
    cs = random_set(6)
    shape = {"surface_points": sample_cuboid_surfaces(cs, 5000, seed=1), "occupancy": grid.pack(grid_occupancy(cs))}
    m = shape_metrics(cs, shape, seed=3)
    assert m["num"] == 6 and m["iou"] == 1.0 and m["cd"] < 0.02
    assert shape_metrics(cs, shape, seed=3) == m
    with pytest.raises(ValueError, match="occupancy"):
        shape_metrics(cs, {"surface_points": shape["surface_points"], "source": "x.npz"})
    assert shape_seed(0, "a") == shape_seed(0, "a") != shape_seed(0, "b")


# -------------------------------------------------------------------------------------------------
# Structure metrics: F-score, stray cuboids, uncovered surface
def face_distance_numpy(points, cs, solid):
    """Independent float64 distance to the nearest cuboid: the nearest point of each of its six face rectangles
    (clamped projection), and 0 inside for a solid cuboid."""
    R = quaternion_to_matrix(torch.as_tensor(cs.rotation)).numpy()  # (M, 3, 3)
    local = np.einsum("mji,nmj->nmi", R, points[:, None, :] - cs.translation[None])  # (N, M, 3)
    best = np.full(local.shape[:2], np.inf)
    for axis in range(3):
        for sign in (-1.0, 1.0):
            q = np.clip(local, -cs.half_size[None], cs.half_size[None])
            q[..., axis] = sign * cs.half_size[None, :, axis]
            best = np.minimum(best, np.linalg.norm(local - q, axis=-1))
    if solid:
        best[(np.abs(local) <= cs.half_size[None]).all(-1)] = 0.0
    return best.min(1)


def box_surface_points(centre, half, n, seed):
    """n points uniform on an axis-aligned box surface (by face area), float64."""
    cs = CuboidSet.from_boxes(np.array([centre]), np.array([half]))
    return sample_cuboid_surfaces(cs, n, seed)


def test_cuboid_distances_match_the_face_rectangles():
    from fine2coarse.metrics import cuboid_distances

    cs = random_set(3)
    pts = np.random.default_rng(0).uniform(-0.4, 0.4, (500, 3))
    for solid in (False, True):
        np.testing.assert_allclose(cuboid_distances(pts, cs, solid=solid), face_distance_numpy(pts, cs, solid),
                                   atol=1e-12)


def test_fscore_matches_brute_force_and_its_definition():
    from fine2coarse.metrics import FSCORE_TAU, fscore

    cs = random_set(5, M=4)
    gt = sample_cuboid_surfaces(random_set(6, M=4), 3000, seed=1)
    out = fscore(cs, gt, seed=2)
    pred = sample_cuboid_surfaces(cs, 2048, seed=2)
    nn = np.sqrt(((pred[:, None, :] - gt[None]) ** 2).sum(-1)).min(1)
    precision = np.mean(nn <= FSCORE_TAU)
    recall = np.mean(face_distance_numpy(gt, cs, solid=False) <= FSCORE_TAU)
    assert out["precision"] == pytest.approx(precision, abs=1e-12)
    assert out["recall"] == pytest.approx(recall, abs=1e-12)
    assert out["fscore"] == pytest.approx(2 * precision * recall / (precision + recall), abs=1e-12)


def test_fscore_of_the_shape_itself_is_one_and_of_a_far_box_zero():
    from fine2coarse.metrics import fscore

    gt = box_surface_points([0, 0, 0], [0.3, 0.1, 0.2], 4096, seed=0)
    same = CuboidSet.from_boxes(np.zeros((1, 3)), np.array([[0.3, 0.1, 0.2]]))
    assert fscore(same, gt)["fscore"] > 0.99
    far = CuboidSet.from_boxes(np.array([[2.0, 0, 0]]), np.array([[0.3, 0.1, 0.2]]))
    assert fscore(far, gt) == {"precision": 0.0, "recall": 0.0, "fscore": 0.0}


def test_a_floating_cuboid_is_stray_and_a_loose_one_is_not():
    from fine2coarse.metrics import STRAY_DISTANCE, stray_cuboids

    gt = box_surface_points([0, 0, 0], [0.3, 0.05, 0.2], 4096, seed=0)  # a table top
    boxes = CuboidSet.from_boxes(
        np.array([[0, 0, 0], [0, 0.3, 0], [0, 0, 0], [0.29, -0.2, 0.19]]),
        np.array([[0.3, 0.05, 0.2], [0.05, 0.05, 0.05], [0.31, 0.06, 0.21], [0.01, 0.01, 0.01]]))
    # the top itself; a box floating above it; the top 1 cm too large; a speck 15 cm under a corner
    np.testing.assert_array_equal(stray_cuboids(boxes, gt), [False, True, False, True])
    # the rule is the median sample distance: brute force on the same samples
    torch_gen = torch.Generator().manual_seed(0)
    from fine2coarse.geometry import _sample_surface

    r, t, s = boxes.tensors(torch.float64)
    samples = _sample_surface(r, t, s, 256, generator=torch_gen)[0].numpy()
    med = [np.median(np.sqrt(((x[:, None] - gt[None]) ** 2).sum(-1)).min(1)) for x in samples]
    np.testing.assert_array_equal(stray_cuboids(boxes, gt, seed=0), np.array(med) > STRAY_DISTANCE)


def test_uncovered_share_counts_a_missing_leg():
    from fine2coarse.metrics import UNCOVERED_DISTANCE, uncovered_share

    top = box_surface_points([0, 0.2, 0], [0.3, 0.03, 0.2], 3000, seed=0)
    leg = box_surface_points([0.25, -0.05, 0.15], [0.02, 0.22, 0.02], 300, seed=1)
    gt = np.concatenate([top, leg])
    only_top = CuboidSet.from_boxes(np.array([[0, 0.2, 0]]), np.array([[0.3, 0.03, 0.2]]))
    share = uncovered_share(only_top, gt)
    brute = np.mean(face_distance_numpy(gt, only_top, solid=True) > UNCOVERED_DISTANCE)
    assert share == pytest.approx(brute, abs=1e-12)
    assert 0.05 < share <= len(leg) / len(gt)  # the leg, less its top few centimetres
    both = CuboidSet.from_boxes(np.array([[0, 0.2, 0], [0.25, -0.05, 0.15]]),
                                np.array([[0.3, 0.03, 0.2], [0.02, 0.22, 0.02]]))
    assert uncovered_share(both, gt) == 0.0


def test_shape_metrics_carry_the_structure_metrics():
    gt = box_surface_points([0, 0, 0], [0.3, 0.1, 0.2], 4096, seed=0)
    cs = CuboidSet.from_boxes(np.array([[0, 0, 0], [0, 0.5, 0]]), np.array([[0.3, 0.1, 0.2], [0.05, 0.05, 0.05]]))
    cells = np.stack(np.meshgrid(*[grid.cell_centres(32)] * 3, indexing="ij"), -1).reshape(-1, 3)
    occ = inside_numpy(cells, CuboidSet.from_boxes(np.zeros((1, 3)), np.array([[0.3, 0.1, 0.2]])))
    m = shape_metrics(cs, {"surface_points": gt, "occupancy": occ}, resolution=32)
    assert m["num"] == 2 and m["stray"] == 1 and m["uncovered"] == 0.0
    assert 0.5 < m["precision"] < 1.0 and m["recall"] > 0.99


def test_the_thresholds_docs_quote_are_the_code_constants():
    import json
    from pathlib import Path

    from fine2coarse import metrics, refine

    recorded = json.loads((Path(__file__).resolve().parents[1] / "docs/results/structure.json").read_text())
    assert recorded["thresholds"] == {
        "fscore_tau": metrics.FSCORE_TAU, "stray_distance": metrics.STRAY_DISTANCE,
        "uncovered_distance": metrics.UNCOVERED_DISTANCE, "cluster_link": refine.CLUSTER_LINK,
        "spare_share": refine.SPARE_SHARE, "min_cluster_share": refine.MIN_CLUSTER_SHARE,
        "move_rounds": refine.MOVE_ROUNDS, "move_radius": refine.MOVE_RADIUS, "split_gain": refine.SPLIT_GAIN}
