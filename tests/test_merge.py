"""Greedy merging (paper, "Merging primitives"): known configurations, an independent axis-aligned reference
of the whole greedy loop, and invariants (merged boxes contain their ancestors, the sweep is a prefix)."""

import numpy as np
import pytest
import torch
from common import IDENTITY, boxes, quat_z

from fine2coarse.cuboids import CuboidSet
from fine2coarse.geometry import corners, matrix_to_quaternion, points_inside
from fine2coarse.merge import merge_cuboids, merge_trace, pair_ratios


def random_quats(rng, M):
    q = rng.normal(size=(M, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def test_two_touching_boxes_merge_into_their_union():
    cs = boxes([[-0.1, 0, 0], [0.1, 0, 0]], [[0.1, 0.05, 0.03], [0.1, 0.05, 0.03]])
    out = merge_cuboids(cs, threshold=1.0, eps_size=0.01)
    assert len(out) == 1
    np.testing.assert_allclose(np.sort(out.half_size[0]), np.sort([0.2, 0.05, 0.03]), atol=1e-9)
    np.testing.assert_allclose(out.translation[0], [0, 0, 0], atol=1e-9)
    assert out.existence[0] == 1.0
    assert out.ancestors == [0b11]


def test_touching_boxes_need_the_enlargement_at_threshold_one():
    # Face-touching boxes have V_ratio == 1 exactly; the paper's ε_size lifts it above θ_merge = 1.0.
    cs = boxes([[-0.1, 0, 0], [0.1, 0, 0]], [[0.1, 0.05, 0.03]] * 2)
    ratio = merge_trace(cs, stop_below=0.0, eps_size=0.0).steps[0].ratio
    assert ratio == pytest.approx(1.0, abs=1e-12)
    assert len(merge_cuboids(cs, 1.0, eps_size=0.0)) == 2
    # Enlarged by e: (2 (0.1+e)(0.05+e)(0.03+e)) / ((0.2+e)(0.05+e)(0.03+e)) = 2 (0.1+e) / (0.2+e)
    e = 0.01
    assert merge_trace(cs, 0.0, e).steps[0].ratio == pytest.approx(2 * (0.1 + e) / (0.2 + e), rel=1e-9)


def test_two_overlapping_rotated_boxes_merge_into_a_box_that_holds_both():
    q = quat_z(30)
    R = torch.as_tensor(q)[None]
    from fine2coarse.geometry import quaternion_to_matrix

    axis = quaternion_to_matrix(R)[0, :, 0].numpy()  # the boxes' long axis in world coordinates
    cs = boxes([-0.08 * axis, 0.08 * axis], [[0.12, 0.04, 0.04], [0.12, 0.04, 0.04]], rotations=[q, quat_z(33)])
    trace = merge_trace(cs, 1.0, 0.01)
    # Overlapping by a third along their axis: (0.48 + ...) / (0.40 + ...) ≈ 1.2 if aligned; the 3° twist widens BB.
    assert trace.steps and trace.steps[0].ratio > 1.05
    out = trace.at(1.0)
    assert len(out) == 1 and out.ancestors == [0b11]
    # The merged box contains all 16 corners of the two boxes (closed test with a small tolerance).
    pts = corners(*cs.tensors())[0].reshape(1, -1, 3)
    r, t, s = out.tensors()
    assert points_inside(pts, r, t, s + 1e-9).all()
    # and is not much bigger than the union (a tight box in the shared frame).
    assert np.prod(2 * out.half_size[0]) < 1.2 * (0.40 * 0.08 * 0.08)


def test_three_in_a_row_merge_transitively_with_the_right_ancestor_bits():
    cs = boxes([[-0.2, 0, 0], [0, 0, 0], [0.2, 0, 0]], [[0.1, 0.05, 0.05]] * 3, index=[3, 5, 9])
    trace = merge_trace(cs, 1.0, 0.01)
    assert len(trace.steps) == 2  # the second merge uses the merged cuboid of the first
    out = trace.at(1.0)
    assert len(out) == 1
    assert out.ancestors == [(1 << 3) | (1 << 5) | (1 << 9)]
    np.testing.assert_allclose(np.sort(out.half_size[0]), [0.05, 0.05, 0.3], atol=1e-9)
    # Ratios: 2 (0.1 + e) / (0.2 + e) for the first pair (a tie, broken towards the first pair), then
    # (0.3 + 2e) / (0.3 + e) for the merged pair with the third box.
    e = 0.01
    assert trace.steps[0].ratio == pytest.approx(2 * (0.1 + e) / (0.2 + e), rel=1e-9)
    assert trace.steps[1].ratio == pytest.approx((0.3 + 2 * e) / (0.3 + e), rel=1e-9)
    first_only = trace.at((trace.steps[0].ratio + trace.steps[1].ratio) / 2)
    assert first_only.ancestors == [(1 << 3) | (1 << 5), 1 << 9]
    assert list(first_only.index) == [3, 9]


def test_nothing_merges_below_the_threshold():
    far = boxes([[-0.3, 0, 0], [0.3, 0, 0], [0, 0.3, 0]], [[0.05, 0.05, 0.05]] * 3)
    out = merge_cuboids(far, 1.0, 0.01)
    np.testing.assert_array_equal(out.translation, far.translation)
    np.testing.assert_array_equal(out.half_size, far.half_size)
    assert out.ancestors == far.ancestors
    # Touching boxes have ratio 2 (0.1 + e) / (0.2 + e) ≈ 1.048: merged at 1.0, kept apart at 1.2.
    touching = boxes([[-0.1, 0, 0], [0.1, 0, 0]], [[0.1, 0.05, 0.03]] * 2)
    assert len(merge_cuboids(touching, 1.2, 0.01)) == 2
    assert len(merge_cuboids(touching, 1.0, 0.01)) == 1


def test_only_existing_cuboids_take_part():
    cs = boxes([[-0.1, 0, 0], [0.1, 0, 0], [0.5, 0.5, 0.5]], [[0.1, 0.05, 0.03]] * 3, existence=[0.9, 0.4, 0.8])
    out = merge_cuboids(cs, 1.0, 0.01)
    assert len(out) == 2 and out.ancestors == [1, 4]
    np.testing.assert_array_equal(out.existence, [0.9, 0.8])  # unmerged cuboids keep their γ


def test_tiny_and_degenerate_sizes_give_finite_results():
    cs = boxes([[0, 0, 0], [0.0, 0, 0], [0.3, 0, 0]], [[0.1, 0.1, 0.0], [0.0, 0.0, 0.0], [1e-9, 1e-9, 1e-9]])
    trace = merge_trace(cs, 0.0, 0.0)
    assert all(np.isfinite(s.ratio) for s in trace.steps)
    out = merge_cuboids(cs, 1.0, 0.01)
    assert np.isfinite(out.half_size).all() and np.isfinite(out.rotation).all()


def test_empty_and_single_sets_pass_through():
    one = boxes([[0, 0, 0]], [[0.1, 0.1, 0.1]])
    assert len(merge_cuboids(one, 1.0, 0.01)) == 1
    empty = boxes([[0, 0, 0]], [[0.1, 0.1, 0.1]], existence=[0.1])
    assert len(merge_cuboids(empty, 1.0, 0.01)) == 0
    with pytest.raises(ValueError, match="eps_size"):
        merge_cuboids(one, 1.0, -0.1)


def _reference_axis_aligned_merge(lo, hi, threshold, eps):
    """Greedy merge of axis-aligned boxes [lo, hi], written from scratch in float64 numpy: every round
    re-scores all pairs with the AABB of the pair (the minimal box of two axis-aligned boxes)."""
    lo, hi = [list(map(np.array, lo)), list(map(np.array, hi))]
    anc = [1 << m for m in range(len(lo))]
    alive = list(range(len(lo)))
    while len(alive) > 1:
        best = None
        for a in range(len(alive)):
            for b in range(a + 1, len(alive)):
                i, j = alive[a], alive[b]
                li, hi_i, lj, hj = lo[i] - eps, hi[i] + eps, lo[j] - eps, hi[j] + eps
                v = np.prod(hi_i - li) + np.prod(hj - lj)
                bb = np.prod(np.maximum(hi_i, hj) - np.minimum(li, lj))
                if best is None or v / bb > best[0]:
                    best = (v / bb, i, j)
        if not best[0] > threshold:
            break
        _, i, j = best
        vi, vj = np.prod(hi[i] - lo[i]), np.prod(hi[j] - lo[j])
        keep, drop = (i, j) if vi >= vj else (j, i)
        lo[keep], hi[keep] = np.minimum(lo[i], lo[j]), np.maximum(hi[i], hi[j])
        anc[keep] |= anc[drop]
        alive.remove(drop)
    return [(lo[k], hi[k], anc[k]) for k in alive]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_greedy_loop_matches_an_axis_aligned_reference(seed):
    rng = np.random.default_rng(seed)
    M = 12
    lo = rng.uniform(-0.4, 0.2, (M, 3))
    hi = lo + rng.uniform(0.02, 0.25, (M, 3))
    cs = boxes((lo + hi) / 2, (hi - lo) / 2)
    for theta in (0.6, 0.9, 1.0, 1.2):
        out = merge_cuboids(cs, theta, 0.01)
        ref = _reference_axis_aligned_merge(lo, hi, theta, 0.01)
        assert len(out) == len(ref)
        out_lo, out_hi = out.translation - np.abs(out.half_size), out.translation + np.abs(out.half_size)
        got = sorted(zip(out.ancestors, out_lo, out_hi), key=lambda x: x[0])
        ref = sorted(((a, lo, hi) for lo, hi, a in ref), key=lambda x: x[0])
        for (ga, gl, gh), (ra, rl, rh) in zip(got, ref):
            assert ga == ra
            # the merged box may come out in a permuted axis order; compare its world-space AABB
            k = [out.ancestors.index(ga)]
            r, t, s = CuboidSet(out.rotation[k], out.translation[k], out.half_size[k], [1], [0]).tensors()
            c = corners(r, t, s)[0, 0].numpy()
            np.testing.assert_allclose(c.min(0), rl, atol=1e-9)
            np.testing.assert_allclose(c.max(0), rh, atol=1e-9)


def test_merged_boxes_contain_their_ancestors_and_the_sweep_is_a_prefix():
    rng = np.random.default_rng(3)
    M = 24
    cs = CuboidSet(random_quats(rng, M), rng.uniform(-0.3, 0.3, (M, 3)), rng.uniform(0.02, 0.12, (M, 3)), np.ones(M),
                   np.arange(M))
    trace = merge_trace(cs, 0.3, 0.01)
    counts = []
    for theta in (0.3, 0.5, 0.8, 1.0, 1.2, 1.5):
        out = trace.at(theta)
        direct = merge_cuboids(cs, theta, 0.01)
        assert out.ancestors == direct.ancestors
        np.testing.assert_allclose(out.half_size, direct.half_size)
        counts.append(len(out))
        # the ancestor masks partition the predicted cuboids
        assert sum(out.ancestors) == (1 << M) - 1
        for k, a in enumerate(out.ancestors):
            members = [m for m in range(M) if a >> m & 1]
            pts = corners(*cs.subset(members).tensors())[0].reshape(1, -1, 3)
            r, t, s = out.subset([k]).tensors()
            assert points_inside(pts, r, t, s + 1e-7).all()
    assert counts == sorted(counts)  # a higher θ_merge never keeps fewer cuboids
    assert counts[0] < M


def test_pair_ratio_of_identical_boxes_is_two():
    r = torch.tensor([IDENTITY, matrix_to_quaternion(torch.eye(3)).tolist()], dtype=torch.float64)
    t = torch.zeros(2, 3, dtype=torch.float64)
    s = torch.tensor([[0.1, 0.2, 0.3]] * 2, dtype=torch.float64)
    ratio, *_ = pair_ratios(r, t, s, torch.tensor([[0, 1]]), 0.0)
    assert float(ratio) == pytest.approx(2.0, rel=1e-12)


def test_groups_name_the_merged_cuboid_of_every_predicted_one():
    cs = boxes([[-0.2, 0, 0], [0, 0, 0], [0.2, 0, 0], [0, 0.4, 0]], [[0.1, 0.05, 0.05]] * 3 + [[0.02] * 3])
    trace = merge_trace(cs, 1.0, 0.01)
    assert trace.groups(1.0).tolist() == [0, 0, 0, 1]
    assert trace.groups(5.0).tolist() == [0, 1, 2, 3]


def test_twisted_pair_merges_at_the_minimal_box_ratio():
    """The paper's motivating case: two equal cuboids twisted by 45 degrees about a shared long axis overlap
    along it, V_ratio = 1 / cos^2(pi/8) = 1.17 (the minimal box), so they merge at theta_merge = 1.1, not 1.2."""
    a = np.radians(45) / 2
    cs = boxes([[0, 0, 0], [0, 0, 0]], [[0.3, 0.05, 0.05]] * 2, rotations=[IDENTITY, [np.cos(a), np.sin(a), 0, 0]])
    ratio = merge_trace(cs, 0.0, eps_size=0.0).steps[0].ratio
    assert ratio == pytest.approx(1 / np.cos(np.pi / 8) ** 2, rel=1e-9)
    assert len(merge_cuboids(cs, 1.1, eps_size=0.0)) == 1
    assert len(merge_cuboids(cs, 1.2, eps_size=0.0)) == 2


def test_set_pair_ratios_and_largest_pair_ratio_match_the_first_greedy_merge():
    from fine2coarse.merge import largest_pair_ratio, set_pair_ratios

    rng = np.random.default_rng(3)
    for M in (2, 3, 6):
        cs = boxes(rng.uniform(-0.2, 0.2, (M, 3)), rng.uniform(0.03, 0.15, (M, 3)), random_quats(rng, M))
        ratios = set_pair_ratios(cs, 0.01)
        assert ratios.shape == (M * (M - 1) // 2,)
        assert largest_pair_ratio(cs, 0.01) == pytest.approx(merge_trace(cs, 0.0, 0.01).steps[0].ratio, abs=1e-12)
        assert set_pair_ratios(cs, 0.01, [[0, 1]])[0] == pytest.approx(ratios[0], abs=1e-12)
    # two face-touching boxes side by side: exactly 1 without ε_size
    touching = boxes([[-0.1, 0, 0], [0.1, 0, 0]], [[0.1, 0.05, 0.03]] * 2)
    assert set_pair_ratios(touching, 0.0)[0] == pytest.approx(1.0, abs=1e-9)
    assert np.isnan(largest_pair_ratio(boxes([[0, 0, 0]], [[0.1, 0.1, 0.1]]), 0.01))
