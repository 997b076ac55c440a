# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.8
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 07 · Merging primitives: solutions
#
# Solutions to the exercises of `07_merging`. Each cell runs on its own (it rebuilds what it needs).
#
# **Runtime** (measured, 2 shared CPU cores, one torch thread): learner mode 4 s, fast mode (`F2C_FAST=1`) 4 s.

# %% tags=["parameters"]
import os

FAST = os.environ.get("F2C_FAST", "0") == "1"

# %%
import numpy as np
import torch

from fine2coarse import vis
from fine2coarse.cuboids import CuboidSet
from fine2coarse.geometry import corners
from fine2coarse.merge import merge_trace, pair_ratios

box_set = vis.box_set  # CuboidSet from centres, half sizes (identity rotations, γ = 1, indices 0..M-1)


# %% [markdown]
# ## 1. ε_size and the thresholds at which touching boxes merge
#
# For two face-touching boxes of half sizes (a, b, c) side by side along x, the enlarged ratio is
# 2(a + ε)/(2a + ε): it merges for θ_merge below that value. The ratio of a pair is recorded in its merge step, so
# we read the largest θ_merge at which each merge still happens off the trace.

# %%
touching = box_set([[-0.1, 0, 0], [0.1, 0, 0]], [[0.1, 0.05, 0.05]] * 2)
row = box_set([[-0.2, 0, 0], [0, 0, 0], [0.2, 0, 0]], [[0.1, 0.05, 0.05]] * 3)
thin = box_set([[-0.1, 0, 0], [0.1, 0, 0]], [[0.1, 0.005, 0.005]] * 2)
for eps in (0.0, 0.01, 0.03):
    for name, cs in (("touching", touching), ("row of three", row), ("thin touching", thin)):
        ratios = [round(s.ratio, 4) for s in merge_trace(cs, 0.0, eps).steps]
        print(f"ε_size = {eps:4.2f}  {name:14s} merge ratios {ratios}")
    a = 0.1
    assert np.isclose(merge_trace(touching, 0.0, eps).steps[0].ratio, 2 * (a + eps) / (2 * a + eps))

# %% [markdown]
# With ε_size = 0 touching boxes score exactly 1 and never pass θ_merge = 1.0. The ratio only depends on the size
# *along the touching axis* here, so the thin pair scores the same as the fat one in this aligned case. ε_size
# matters more for thin cuboids once they are slightly misaligned: a small tilt of a thin cuboid makes its bounding
# box much bigger relative to its own volume. Try it:

# %%
def tilted(cs, deg):
    a = np.radians(deg) / 2
    q = cs.rotation.copy()
    q[1] = [np.cos(a), 0, 0, np.sin(a)]
    return CuboidSet(q, cs.translation, cs.half_size, cs.existence, cs.index)


for name, cs in (("fat", touching), ("thin", thin)):
    for eps in (0.0, 0.01):
        r = merge_trace(tilted(cs, 3.0), -1.0, eps).steps[0].ratio
        print(f"{name:5s} pair, 3° tilt, ε_size = {eps:4.2f}: V_ratio = {r:.3f}")

# %% [markdown]
# ## 2. Num(θ_merge) and its cost in IoU, on the lesson's prediction
#
# The lesson's prediction: the shipped airplane checkpoint on the airplane test shape with the largest pair ratio,
# through the package's pipeline (`abstraction.abstract_batch`: γ > 0.5, surplus cuboids discarded), so the cuboids
# that merging starts from are the lesson's.
# Num(θ) is a step function: merge k happens for θ_merge below its ratio, provided every earlier ratio is above θ
# too (the greedy loop stops at the first ratio <= θ). So the recorded trace gives every step at once.

# %%
import itertools

from fine2coarse import course
from fine2coarse.abstraction import abstract_batch
from fine2coarse.checkpoints import load_model
from fine2coarse.config import Config
from fine2coarse.data.dataset import PreparedDataset
from fine2coarse.metrics import shape_metrics

CATEGORY = "airplane"
model, mcfg, _ = load_model(course.checkpoint(CATEGORY))
prepared = PreparedDataset(course.shapes_dir())
shapes = [prepared.load(r) for r in prepared.records(split="test", category=CATEGORY)]
sets = [ab.kept for ab in abstract_batch(model, mcfg, shapes, category=CATEGORY)]


def best_ratio(cs):
    e = cs.existing()
    r, t, s = (torch.as_tensor(x, dtype=torch.float64) for x in (e.rotation, e.translation, e.half_size))
    return float(pair_ratios(r, t, s, torch.tensor(list(itertools.combinations(range(len(e)), 2))), mcfg.eps_size)[0].max())


pick = int(np.argmax([best_ratio(cs) for cs in sets]))
prediction, shape = sets[pick], shapes[pick]
trace = merge_trace(prediction, 0.5, mcfg.eps_size)
kappa_min = Config().kappa_min_for(CATEGORY)
K = len(trace.initial)
base = shape_metrics(trace.initial, shape, seed=0)
print(f"{shape['source']}: {K} cuboids with γ > 0.5 (κ_min = {kappa_min}); without merging IoU {100 * base['iou']:.1f}%")
prefix_min = np.minimum.accumulate([step.ratio for step in trace.steps])
for theta_k in sorted(set(prefix_min.tolist()), reverse=True):  # equal prefix minima: several merges at once
    merged = trace.at(theta_k - 1e-9)
    m = shape_metrics(merged, shape, seed=0)
    print(f"θ_merge < {theta_k:.4f}: Num {len(merged)}  IoU {100 * m['iou']:.1f}% "
          f"(cost {100 * (base['iou'] - m['iou']):+.1f} points)  CD {m['cd']:.4f}")
    assert len(merged) == K - int(np.sum(prefix_min >= theta_k))
theta0 = Config().merge_threshold_for(CATEGORY)
print(f"at the paper's θ_merge = {theta0}: Num {len(trace.at(theta0))}")
free = [step for step in trace.steps if step.ratio > theta0]
assert len(trace.at(theta0)) == K - len(free), "the merges above θ_merge are the ones done at θ_merge"
first = trace.steps[0]
assert first.ratio > 1, "the first merge is of an overlapping pair"
merged_first = shape_metrics(trace.at(first.ratio - 1e-9), shape, seed=0)
assert base["iou"] - merged_first["iou"] < 0.005, "the merge above 1 is free"

# %% [markdown]
# Expected output: the picked plane (the test plane whose kept cuboids hold the largest pair ratio; its name is
# printed), its cuboids with γ > 0.5 after the surplus specks are discarded, then one line per step of Num(θ_merge):
# each merge with its IoU cost. The cell asserts what holds whatever the checkpoint: the merges above the paper's
# plane θ_merge are exactly the ones done at θ_merge, and the first merge is of an overlapping pair (ratio above 1)
# and costs under half a point of IoU: two cuboids that overlap add almost no empty space in their common box.
# Merges of pairs with V^ratio < 1 fill empty space and cost IoU; Num need not reach κ_min at any θ_merge.

# %% [markdown]
# ## 3. Axis-aligned bounding boxes only
#
# The AABB of two cuboids bounds all 16 corners along x, y, z. For axis-aligned cuboids it is the minimal box, so
# both ratios agree; for rotated cuboids the AABB is larger than the oriented box and the ratio smaller.

# %%
def aabb_ratio(cs, i, j, eps):
    sub = cs.subset([i, j])
    r, t, s = sub.tensors()
    c = corners(r, t, s + eps)[0].reshape(-1, 3)
    bb = (c.max(0).values - c.min(0).values).prod()
    return float((8 * (s + eps).prod(-1)).sum() / bb)


def obb_ratio(cs, i, j, eps):
    r, t, s = (torch.as_tensor(a, dtype=torch.float64) for a in (cs.rotation, cs.translation, cs.half_size))
    return float(pair_ratios(r, t, s, torch.tensor([[i, j]]), eps)[0])


rng = np.random.default_rng(0)
q = rng.normal(size=(2, 4))
q /= np.linalg.norm(q, axis=1, keepdims=True)
rotated = CuboidSet(q, [[-0.05, 0, 0], [0.05, 0, 0]], [[0.1, 0.04, 0.03]] * 2, np.ones(2), np.arange(2))
for name, cs in (("axis-aligned touching", touching), ("rotated pair", rotated)):
    print(f"{name:22s} OBB ratio {obb_ratio(cs, 0, 1, 0.01):.3f}   AABB ratio {aabb_ratio(cs, 0, 1, 0.01):.3f}")
assert np.isclose(obb_ratio(touching, 0, 1, 0.01), aabb_ratio(touching, 0, 1, 0.01))

# %% [markdown]
# On the lesson's prediction (the plane of exercise 2): every pair of its kept cuboids, oriented box of
# `merge.pair_ratios` against the AABB, largest differences first.

# %%
e = prediction.existing()
rows = []
for i, j in itertools.combinations(range(len(e)), 2):
    rows.append((i, j, obb_ratio(e, i, j, mcfg.eps_size), aabb_ratio(e, i, j, mcfg.eps_size)))
rows.sort(key=lambda x: -(x[2] - x[3]))
for i, j, o, a in rows[:5]:
    print(f"pair ({i}, {j}): OBB ratio {o:.3f}  AABB ratio {a:.3f}  difference {o - a:+.3f}")
assert all(o >= a - 1e-9 for _, _, o, a in rows), "the minimal box is never larger than the AABB"
assert any(o > 1.0 for _, _, o, _ in rows) and all(a <= 1.0 for _, _, _, a in rows), "AABB merging at 1.0: no merge"

# %% [markdown]
# Expected output: the AABB ratio is never larger than the minimal box's (`merge.pair_ratios` takes the
# minimal-volume box, so its box is never larger than the AABB, which holds empty corners). The cell asserts it for
# every pair, and that some pair scores above 1 with the minimal box while no pair does with the AABB: an AABB-only
# merge at θ_merge = 1.0 would merge nothing on this shape. For axis-aligned pairs both agree (the first print).

# %% [markdown]
# ## Implement it: ★★ V^ratio with a minimal box and ★★★ the greedy merge
#
# The answers, run through the lesson's checker cells (every case must agree with `fine2coarse.merge`).

# %%
from fine2coarse import geometry
from fine2coarse.course import check_exercise, random_cuboid_set
from fine2coarse.merge import set_pair_ratios

SIGNS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=np.float64)  # (8, 3)


def corners_of(cub, i, grow=0.0):
    """The 8 corners (8, 3) of cuboid i with half sizes grown by `grow`, and its rotation matrix (3, 3)."""
    R = geometry.quaternion_to_matrix(torch.as_tensor(cub.rotation[i])).numpy()
    return cub.translation[i] + (SIGNS * (cub.half_size[i] + grow)) @ R.T, R


def my_pair_ratio(cub, i, j, eps_size):
    ci, Ri = corners_of(cub, i, eps_size)
    cj, Rj = corners_of(cub, j, eps_size)
    _, _, s_bb = geometry.minimal_bounding_box(np.concatenate([ci, cj]), np.stack([Ri, Rj]))
    return (8 * np.prod(cub.half_size[i] + eps_size) + 8 * np.prod(cub.half_size[j] + eps_size)) / (8 * np.prod(s_bb))


def my_merge_groups(cub, threshold, eps_size):
    cub = CuboidSet.from_boxes(cub.translation.copy(), cub.half_size.copy(), cub.rotation.copy())  # a copy to edit
    groups = [[k] for k in range(len(cub))]
    alive = list(range(len(cub)))
    while len(alive) > 1:
        best, i, j = max((my_pair_ratio(cub, a, b, eps_size), a, b) for a, b in itertools.combinations(alive, 2))
        if not best > threshold:
            break
        keep, drop = (i, j) if np.prod(cub.half_size[i]) >= np.prod(cub.half_size[j]) else (j, i)
        ci, Ri = corners_of(cub, i)
        cj, Rj = corners_of(cub, j)
        q, t, s = geometry.minimal_bounding_box(np.concatenate([ci, cj]), np.stack([Ri, Rj]))  # BB_ij as given
        cub.rotation[keep], cub.translation[keep], cub.half_size[keep] = q, t, s
        groups[keep] += groups[drop]
        alive.remove(drop)
    return sorted(sorted(groups[k]) for k in alive)


def package_groups(cub, threshold, eps_size):
    """The input positions that merge_trace puts into each final cuboid, as a sorted list of sorted lists."""
    ended_in = merge_trace(cub, threshold, eps_size).groups(threshold)
    return sorted(sorted(np.flatnonzero(ended_in == k).tolist()) for k in np.unique(ended_in))


rng = np.random.default_rng(7)
cases = [(random_cuboid_set(rng, 6), i, j, eps) for i, j in ((0, 1), (2, 5), (3, 4)) for eps in (0.0, 0.01)]
assert check_exercise(my_pair_ratio, lambda c, i, j, eps: float(set_pair_ratios(c, eps, [[i, j]])[0]), cases,
                      atol=1e-7, name="my_pair_ratio")
cases = [(random_cuboid_set(rng, M), theta, 0.01) for M, theta in ((3, 0.5), (5, 0.6), (6, 0.7), (8, 0.8))]
print("the package's groups:", [package_groups(*c) for c in cases])
assert check_exercise(my_merge_groups, package_groups, cases, name="my_merge_groups")
