"""Test-time refinement (fine2coarse/refine.py): the objective's gradients, a known answer in float64,
determinism, and that refined cuboids keep their index, ancestors and gamma."""

import dataclasses

import numpy as np
import pytest
import torch
from common import quat_z

from fine2coarse.config import preset
from fine2coarse.cuboids import CuboidSet
from fine2coarse.geometry import corners, quaternion_to_matrix, sample_surface, sample_volume
from fine2coarse.refine import Adam, _pool, cosine_factor, part_changes, refine_cuboid_sets, refine_objective

CFG = preset("cpu")


def box_points(t, s, n=2048, seed=0):
    """Surface and volume points of one axis-aligned box (float64)."""
    r = torch.tensor([[[1.0, 0, 0, 0]]], dtype=torch.float64)
    tt = torch.tensor([[t]], dtype=torch.float64)
    ss = torch.tensor([[s]], dtype=torch.float64)
    g = torch.Generator().manual_seed(seed)
    surface = sample_surface(r, tt, ss, n, generator=g)[0, 0].numpy()
    return surface, sample_volume(r, tt, ss, n, generator=g)[0, 0].numpy()


def one(t, s, q=(1.0, 0, 0, 0), index=5, ancestors=None, gamma=0.8):
    return CuboidSet(np.array([q]), np.array([t]), np.array([s]), np.array([gamma]), np.array([index]),
                     [ancestors or (1 << index)])


def test_gradcheck_of_the_refine_objective():
    torch.manual_seed(0)
    B, M, N = 2, 2, 24
    r = torch.nn.functional.normalize(torch.randn(B, M, 4, dtype=torch.float64), dim=-1).requires_grad_()
    t = (0.2 * torch.randn(B, M, 3, dtype=torch.float64)).requires_grad_()
    s = (0.1 + 0.1 * torch.rand(B, M, 3, dtype=torch.float64)).requires_grad_()
    gamma = torch.tensor([[1.0, 1.0], [1.0, 0.0]], dtype=torch.float64)  # shape 1 has one real cuboid
    surf = 0.3 * torch.randn(B, N, 3, dtype=torch.float64)
    vol = 0.2 * torch.randn(B, N, 3, dtype=torch.float64)

    def f(r, t, s):
        return refine_objective(r, t, s, gamma, surf, vol, CFG, J=6, counts=[2, 1])

    assert torch.autograd.gradcheck(f, (r, t, s), eps=1e-6, atol=1e-5)


def test_the_objective_on_subsets_of_the_points_float64():
    """Eq. 3 over a fresh subset per step (refine.POOL_POINTS): every point when the subset is the pool, an
    unbiased estimate of the mean over every point otherwise, and differentiable."""
    torch.manual_seed(1)
    B, M, N = 1, 2, 40
    r = torch.nn.functional.normalize(torch.randn(B, M, 4, dtype=torch.float64), dim=-1)
    t = 0.2 * torch.randn(B, M, 3, dtype=torch.float64)
    s = 0.1 + 0.1 * torch.rand(B, M, 3, dtype=torch.float64)
    gamma = torch.ones(B, M, dtype=torch.float64)
    surf = 0.3 * torch.randn(B, N, 3, dtype=torch.float64)
    vol = 0.2 * torch.randn(B, N, 3, dtype=torch.float64)

    def f(cfg, subset, seed=0, r=r, t=t, s=s):
        g = [torch.Generator().manual_seed(seed)]
        return refine_objective(r, t, s, gamma, surf, vol, cfg, J=6, generators=g, subset=subset)

    assert torch.equal(f(CFG, (N, N)), f(CFG, None))
    points_only = dataclasses.replace(CFG, alpha=0.0)  # Eq. 3 alone: the samples of Eq. 1 do not enter
    full = f(points_only, None).item()
    mean = np.mean([f(points_only, (8, 8), seed=k).item() for k in range(3000)])
    assert abs(mean - full) < 0.02 * full
    assert f(points_only, (8, 8), seed=1).item() != f(points_only, (8, 8), seed=2).item()
    rr, tt, ss = (x.clone().requires_grad_() for x in (r, t, s))
    assert torch.autograd.gradcheck(lambda a, b, c: f(CFG, (8, 8), 3, a, b, c), (rr, tt, ss), eps=1e-6, atol=1e-5)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_the_adam_steps_are_torch_adam_with_its_cosine_schedule_bit_for_bit(dtype):
    gen = torch.Generator().manual_seed(3)
    target = torch.randn(5, 3, generator=gen, dtype=dtype)
    start = [torch.randn(5, 3, generator=gen, dtype=dtype), torch.randn(4, generator=gen, dtype=dtype)]
    steps, lr = 40, 0.02

    def loss(a, b):  # a non-quadratic loss, so the moments vary from step to step
        return ((a - target) ** 2).sum().sqrt() + (b.sin() * a[:4, 0]).sum() + (b**4).sum()

    mine = [x.clone().requires_grad_() for x in start]
    theirs = [x.clone().requires_grad_() for x in start]
    opt = Adam(mine)
    ref = torch.optim.Adam(theirs, lr=lr)
    sched = torch.optim.lr_scheduler.LambdaLR(ref, lambda k: cosine_factor(k, steps))
    for k in range(steps):
        opt.zero_grad()
        loss(*mine).backward()
        opt.step(lr * cosine_factor(k, steps))
        ref.zero_grad(set_to_none=True)
        loss(*theirs).backward()
        ref.step()
        sched.step()
    for a, b in zip(mine, theirs):
        assert torch.equal(a.detach(), b.detach())
    assert not torch.equal(mine[0].detach(), start[0])  # the steps moved the parameters


def test_the_point_pool_keeps_every_point_of_a_small_cloud():
    points = np.random.default_rng(0).normal(size=(300, 3)).astype(np.float32)
    pool = _pool(points, 1000, seed=4)
    assert pool.shape == (1000, 3)
    np.testing.assert_array_equal(pool[:300], points)
    assert len(np.unique(_pool(np.random.default_rng(1).normal(size=(5000, 3)), 1000, seed=4), axis=0)) == 1000


def test_a_shifted_box_refines_back_onto_the_box_float64():
    t_true, s_true = [0.05, 0.0, -0.02], [0.2, 0.1, 0.05]
    surf, vol = box_points(t_true, s_true)
    start = one([0.09, -0.03, 0.0], [0.24, 0.08, 0.06], q=quat_z(6))
    (out,), (info,) = refine_cuboid_sets([start], [surf], [vol], CFG, steps=300, lr=0.01, dtype=torch.float64)
    assert info["loss_after"] < 0.2 * info["loss_before"]
    np.testing.assert_allclose(out.translation[0], t_true, atol=0.006)
    # the box's axes: compare the extents along the world axes (the box may come back with its axes permuted)
    R = quaternion_to_matrix(torch.as_tensor(out.rotation))[0].numpy()
    extents = np.abs(R) @ out.half_size[0]
    np.testing.assert_allclose(extents, s_true, atol=0.006)
    angle = np.degrees(np.arccos(np.clip(np.abs(R).max(0).min(), -1, 1)))
    assert angle < 2.0


def test_refinement_keeps_index_ancestors_gamma_and_order_and_lowers_the_loss():
    surf, vol = box_points([0.0, 0.0, 0.0], [0.2, 0.1, 0.1])
    cs = CuboidSet(np.array([[1.0, 0, 0, 0], quat_z(10)]), np.array([[-0.1, 0.02, 0], [0.12, -0.01, 0.01]]),
                   np.array([[0.08, 0.12, 0.09], [0.11, 0.08, 0.1]]), np.array([0.9, 0.6]), np.array([7, 3]),
                   [0b10000000, 0b1000], source="s", center=np.ones(3), scale=2.0)
    (out,), (info,) = refine_cuboid_sets([cs], [surf], [vol], CFG, steps=40)
    assert out.index.tolist() == [7, 3] and out.ancestors == cs.ancestors
    np.testing.assert_array_equal(out.existence, cs.existence)
    assert out.source == "s" and out.scale == 2.0 and np.all(out.center == 1)
    assert info["loss_after"] < info["loss_before"]
    np.testing.assert_allclose(np.linalg.norm(out.rotation, axis=1), 1.0, atol=1e-6)
    assert np.all(out.half_size > 0)
    assert not np.allclose(out.translation, cs.translation)


def test_a_shape_refinement_made_worse_keeps_its_start():
    # the exact box, one step of a far too large rate: the loss rises, so the shape comes back as it went in
    t, size = [0.05, 0.0, -0.02], [0.2, 0.1, 0.05]
    surf, vol = box_points(t, size)
    exact, shifted = one(t, size), one([0.09, -0.03, 0.0], [0.24, 0.08, 0.06])
    outs, infos = refine_cuboid_sets([exact, shifted], [surf, surf], [vol, vol], CFG, steps=1, lr=0.5)
    assert infos[0]["kept_start"] and infos[0]["loss_after"] == infos[0]["loss_before"]
    assert outs[0] is exact
    # the same steps from a poor start can only be judged by the loss: whichever way, never worse than the start
    assert infos[1]["loss_after"] <= infos[1]["loss_before"]
    assert infos[1]["kept_start"] == (outs[1] is shifted)
    (good,), (info,) = refine_cuboid_sets([shifted], [surf], [vol], CFG, steps=40)
    assert not info["kept_start"] and info["loss_after"] < info["loss_before"]


def test_refinement_is_deterministic_and_independent_of_the_batch():
    surf_a, vol_a = box_points([0.0, 0.0, 0.0], [0.2, 0.1, 0.1], seed=1)
    surf_b, vol_b = box_points([0.1, 0.0, 0.0], [0.1, 0.2, 0.1], seed=2)
    a = one([0.02, 0.0, 0.0], [0.15, 0.1, 0.1])
    b = CuboidSet(np.array([[1.0, 0, 0, 0]] * 2), np.array([[0.1, 0.1, 0], [0.1, -0.1, 0]]),
                  np.array([[0.1, 0.1, 0.1]] * 2), np.ones(2), np.array([0, 1]))
    first, _ = refine_cuboid_sets([a, b], [surf_a, surf_b], [vol_a, vol_b], CFG, steps=20, seeds=[3, 4])
    again, _ = refine_cuboid_sets([a, b], [surf_a, surf_b], [vol_a, vol_b], CFG, steps=20, seeds=[3, 4])
    alone, _ = refine_cuboid_sets([b], [surf_b], [vol_b], CFG, steps=20, seeds=[4])
    for x, y in zip(first, again):
        np.testing.assert_array_equal(x.translation, y.translation)
        np.testing.assert_array_equal(x.half_size, y.half_size)
        np.testing.assert_array_equal(x.rotation, y.rotation)
    np.testing.assert_allclose(first[1].translation, alone[0].translation, atol=1e-5)
    np.testing.assert_allclose(first[1].half_size, alone[0].half_size, atol=1e-5)


def test_zero_steps_returns_the_input_and_bad_steps_are_named():
    surf, vol = box_points([0.0, 0.0, 0.0], [0.2, 0.1, 0.1])
    a = one([0.02, 0.0, 0.0], [0.15, 0.1, 0.1])
    (out,), _ = refine_cuboid_sets([a], [surf], [vol], CFG, steps=0)
    assert out is a
    with pytest.raises(ValueError, match="steps = -1"):
        refine_cuboid_sets([a], [surf], [vol], CFG, steps=-1)


def test_part_changes_counts_cuboids_that_move_to_another_part():
    surf_a, _ = box_points([-0.3, 0.0, 0.0], [0.1, 0.1, 0.1], n=512)
    surf_b, _ = box_points([0.3, 0.0, 0.0], [0.1, 0.1, 0.1], n=512)
    pts = np.concatenate([surf_a, surf_b])
    labels = np.r_[np.zeros(512, int), np.ones(512, int)]
    before = CuboidSet(np.array([[1.0, 0, 0, 0]] * 2), np.array([[-0.3, 0, 0], [0.3, 0, 0]]),
                       np.array([[0.1, 0.1, 0.1]] * 2), np.ones(2), np.array([0, 1]))
    assert part_changes(before, before, pts, labels) == {"cuboids": 2, "changed": 0}
    swapped = CuboidSet(before.rotation, before.translation[::-1].copy(), before.half_size, np.ones(2),
                        np.array([0, 1]))
    assert part_changes(before, swapped, pts, labels) == {"cuboids": 2, "changed": 2}
    # matched by index: a cuboid the moves removed, or re-seated under a fresh index, has changed
    reseated = CuboidSet(before.rotation, before.translation, before.half_size, np.ones(2), np.array([0, 32]))
    assert part_changes(before, reseated, pts, labels) == {"cuboids": 2, "changed": 1}
    assert part_changes(before, before.subset([0]), pts, labels) == {"cuboids": 2, "changed": 1}


def test_part_changes_skips_cuboids_that_covered_no_part():
    surf_a, _ = box_points([-0.3, 0.0, 0.0], [0.1, 0.1, 0.1], n=512)
    pts, labels = surf_a, np.zeros(512, int)
    speck = CuboidSet(np.array([[1.0, 0, 0, 0]] * 2), np.array([[-0.3, 0, 0], [0.5, 0.5, 0.5]]),
                      np.array([[0.1, 0.1, 0.1], [0.01, 0.01, 0.01]]), np.ones(2), np.array([0, 1]))
    assert part_changes(speck, speck, pts, labels) == {"cuboids": 1, "changed": 0}


# -------------------------------------------------------------------------------------------------
# Structure moves: re-seat, add, remove
TOP = ([0.0, 0.2, 0.0], [0.3, 0.03, 0.2])
LEGS = [([x, -0.05, z], [0.025, 0.22, 0.025]) for x in (-0.25, 0.25) for z in (-0.15, 0.15)]


def table_points(n_top=2400, n_leg=400):
    """Surface points of a four-legged table: a top and four legs (float64)."""
    pts = [box_points(*TOP, n=n_top, seed=0)[0]]
    pts += [box_points(t, s, n=n_leg, seed=k + 1)[0] for k, (t, s) in enumerate(LEGS)]
    return np.concatenate(pts)


def boxes(items, index):
    return CuboidSet.from_boxes(np.array([t for t, _ in items]), np.array([s for _, s in items]),
                                index=np.array(index))


def test_a_floating_cuboid_is_reseated_on_a_missing_leg_and_legs_are_added_up_to_the_cap():
    from fine2coarse.metrics import stray_cuboids, uncovered_share
    from fine2coarse.refine import restructure

    pts = table_points()
    stick = ([0.0, -0.15, 0.35], [0.2, 0.01, 0.01])  # floating in front of the table
    start = boxes([TOP, LEGS[0], stick], [3, 7, 9])
    assert stray_cuboids(start, pts).tolist() == [False, False, True] and uncovered_share(start, pts) > 0.1
    out, moves = restructure(start, pts, cap=5, first_index=32)
    assert moves == {"reseated": 1, "added": 2, "split": 0, "removed": 0}
    assert out.index.tolist() == [3, 7, 32, 33, 34]  # the network's keep theirs; placed ones count up from 32
    assert out.ancestors[:2] == start.ancestors[:2] and out.ancestors[2:] == [1 << 32, 1 << 33, 1 << 34]
    assert uncovered_share(out, pts) == 0.0 and not stray_cuboids(out, pts).any()
    for t, s in LEGS[1:]:  # each new cuboid is one leg's box, less the top 3 cm the top's box covers
        d = np.linalg.norm((out.translation[2:] - np.array(t))[:, [0, 2]], axis=1)
        k = int(np.argmin(d)) + 2
        lo = corners(*out.tensors(torch.float64))[0, k].min(0).values.numpy()
        assert d[k - 2] < 0.005 and np.allclose(np.sort(out.half_size[k])[:2], [0.025, 0.025], atol=0.003)
        assert abs(lo[1] - (t[1] - s[1])) < 0.005  # down to the floor
    capped, moves = restructure(start, pts, cap=3, first_index=32)  # no room: the stick is re-seated, nothing added
    assert moves == {"reseated": 1, "added": 0, "split": 0, "removed": 0} and len(capped) == 3


def test_a_cuboid_inside_another_and_a_copy_are_removed_and_one_cuboid_always_stays():
    from fine2coarse.refine import restructure, spare_cuboids

    pts = box_points(*TOP, n=3000)[0]
    inner = ([0.1, 0.2, 0.0], [0.05, 0.02, 0.05])
    cs = boxes([TOP, inner, TOP], [0, 1, 2])
    assert spare_cuboids(cs, pts, 0.03) == [1, 2]  # the box inside first (nothing alone), then the second copy
    out, moves = restructure(cs, pts, cap=3, first_index=10)
    assert moves == {"reseated": 0, "added": 0, "split": 0, "removed": 2} and len(out) == 1
    far = boxes([([2.0, 2.0, 2.0], [0.1, 0.1, 0.1])], [4])  # covers nothing, but the only cuboid
    assert spare_cuboids(far, pts, 0.03) == []


def test_uncovered_clusters_are_the_separate_parts_largest_first():
    from fine2coarse.refine import uncovered_clusters

    pts = table_points(n_leg=300)
    clusters = uncovered_clusters(boxes([TOP], [0]), pts, 0.03)
    assert len(clusters) == 4  # the four legs below the top's 3 cm
    sizes = [len(c) for c in clusters]
    assert sizes == sorted(sizes, reverse=True) and sum(sizes) <= 4 * 300
    assert uncovered_clusters(boxes([TOP] + LEGS, range(5)), pts, 0.03) == []


def test_refinement_with_moves_covers_the_legs_and_records_its_moves():
    from fine2coarse.metrics import stray_cuboids, uncovered_share
    from fine2coarse.refine import refine_with_moves

    pts = table_points()
    start = boxes([TOP, LEGS[0], ([0.0, -0.15, 0.35], [0.2, 0.01, 0.01])], [3, 7, 9])
    (plain,), _ = refine_with_moves([start], [pts], None, CFG, steps=20, moves=False)
    (out,), (info,) = refine_with_moves([start], [pts], None, CFG, steps=20, caps=[6], first_index=32)
    assert uncovered_share(plain, pts) > 0.1  # gradient steps alone do not find the legs
    assert uncovered_share(out, pts) < 0.01 and not stray_cuboids(out, pts).any()
    placed = info["moves"]["reseated"] + info["moves"]["added"]
    assert placed >= 3 and len(out) == 3 + info["moves"]["added"] - info["moves"]["removed"] <= 6  # 3 legs at least
    for t, _ in LEGS:  # a box on every leg
        assert np.min(np.linalg.norm((out.translation - np.array(t))[:, [0, 2]], axis=1)) < 0.01
    (again,), _ = refine_with_moves([start], [pts], None, CFG, steps=20, caps=[6], first_index=32)
    np.testing.assert_array_equal(again.translation, out.translation)  # deterministic


def test_a_stray_bar_across_two_legs_becomes_the_two_legs():
    from fine2coarse.metrics import stray_cuboids, uncovered_share
    from fine2coarse.refine import restructure

    pts = table_points()
    front = [leg for leg in LEGS if leg[0][2] > 0]  # the two legs at +z
    bar = ([0.0, -0.25, 0.15], [0.27, 0.02, 0.03])  # across both front feet: it covers their bottoms alone
    start = boxes([TOP, LEGS[0], LEGS[2], bar], [1, 2, 3, 4])
    assert stray_cuboids(start, pts).tolist() == [False, False, False, True]
    out, moves = restructure(start, pts, cap=5, first_index=32)
    assert moves == {"reseated": 1, "added": 1, "split": 0, "removed": 0}
    assert uncovered_share(out, pts) == 0.0 and not stray_cuboids(out, pts).any()
    placed = out.translation[out.index >= 32]
    for t, _ in front:  # one placed box per front leg
        assert np.min(np.linalg.norm((placed - np.array(t))[:, [0, 2]], axis=1)) < 0.005


# -------------------------------------------------------------------------------------------------
# Split: a box that swallows two parts
POST = ([-0.2, 0.0, 0.0], [0.04, 0.25, 0.04])  # an L: a post and a beam along its foot
BEAM = ([0.06, -0.21, 0.0], [0.22, 0.04, 0.04])


def test_the_local_fscore_is_the_fscore_of_the_boxes_on_the_part_float64():
    from scipy.spatial import cKDTree

    from fine2coarse.metrics import FSCORE_TAU, cuboid_distances, sample_cuboid_surfaces
    from fine2coarse.refine import _local_fscore

    q = geometry_quaternion(0.4)
    items = [(q, np.array([0.05, 0.0, 0.02]), np.array([0.2, 0.1, 0.05])),
             (np.array([1.0, 0, 0, 0]), np.array(POST[0]), np.array(POST[1]))]
    shape = np.concatenate([box_points(*POST, n=3000)[0], box_points(*BEAM, n=3000, seed=1)[0]])
    own = shape[::2]
    cs = CuboidSet(np.array([b[0] for b in items]), np.array([b[1] for b in items]), np.array([b[2] for b in items]),
                   np.ones(2), np.arange(2))
    tree = cKDTree(shape)
    precision = np.mean(tree.query(sample_cuboid_surfaces(cs, 200_000, seed=3))[0] <= FSCORE_TAU)  # dense reference
    recall = np.mean(cuboid_distances(own, cs) <= FSCORE_TAU)
    want = 2 * precision * recall / (precision + recall)
    assert 0.3 < want < 0.95  # neither trivial case
    assert _local_fscore(items, own, tree, FSCORE_TAU) == pytest.approx(want, abs=0.02)


def geometry_quaternion(angle):
    """A rotation about the axis (1, 2, 3) by `angle` radians, as (w, x, y, z)."""
    axis = np.array([1.0, 2.0, 3.0]) / np.sqrt(14.0)
    return np.r_[np.cos(angle / 2), np.sin(angle / 2) * axis]


def test_a_box_over_an_l_is_split_into_its_arms_and_a_fitting_box_is_not():
    from scipy.spatial import cKDTree

    from fine2coarse.metrics import FSCORE_TAU, cuboid_distances, sample_cuboid_surfaces
    from fine2coarse.refine import cluster_box, split_moves

    post, beam = box_points(*POST, n=2000)[0], box_points(*BEAM, n=2000, seed=1)[0]
    pts = np.concatenate([post, beam])
    whole = CuboidSet.from_boxes(*(np.array([x]) for x in cluster_box(pts)[1:]), index=np.array([4]))
    pieces = split_moves(whole, pts, min_points=40, budget=3)
    assert list(pieces) == [0] and 2 <= len(pieces[0]) <= 4
    split = CuboidSet(np.array([b[0] for b in pieces[0]]), np.array([b[1] for b in pieces[0]]),
                      np.array([b[2] for b in pieces[0]]), np.ones(len(pieces[0])), np.arange(len(pieces[0])))
    for arm in (post, beam):  # both arms on the pieces' faces
        assert np.mean(cuboid_distances(arm, split) <= FSCORE_TAU) > 0.95
    tree = cKDTree(pts)  # and the pieces' faces on the arms, where the single box's hung in the air
    assert np.mean(tree.query(sample_cuboid_surfaces(whole, 4000))[0] <= FSCORE_TAU) < 0.75
    assert np.mean(tree.query(sample_cuboid_surfaces(split, 4000))[0] <= FSCORE_TAU) > 0.9
    assert split_moves(whole, pts, min_points=40, budget=0) == {}  # no room, no split
    fitting = CuboidSet.from_boxes(np.array([POST[0]]), np.array([POST[1]]), index=np.array([0]))
    assert split_moves(fitting, post, min_points=40, budget=3) == {}


def test_restructure_splits_in_place_and_gives_the_new_pieces_fresh_indices():
    from fine2coarse import refine

    pts = np.concatenate([box_points(*POST, n=2000)[0], box_points(*BEAM, n=2000, seed=1)[0]])
    r, t, s = refine.cluster_box(pts)
    start = CuboidSet(np.array([r]), np.array([t]), np.array([s]), np.ones(1), np.array([6]), [0b1100000])
    out, moves = refine.restructure(start, pts, cap=3, first_index=20)
    assert moves["split"] == len(out) - 1 >= 1 and moves["added"] == moves["split"] and len(out) <= 3
    assert out.index.tolist() == [6] + list(range(20, 20 + len(out) - 1))  # the first piece keeps place and index
    assert out.ancestors == [0b1100000] * len(out)  # the pieces keep the co-segmentation key of the cuboid they split
    assert np.all(out.half_size[0] < s + 1e-9) and out.half_size[0].prod() < 0.8 * s.prod()  # tighter than the box
