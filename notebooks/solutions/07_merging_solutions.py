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

# %% tags=["parameters"]
import os

FAST = os.environ.get("F2C_FAST", "0") == "1"

# %%
import numpy as np
import torch

from fine2coarse.cuboids import CuboidSet
from fine2coarse.geometry import corners
from fine2coarse.merge import merge_trace, pair_ratios


def box_set(centres, halves, index=None):
    M = len(centres)
    return CuboidSet(np.tile([1.0, 0, 0, 0], (M, 1)), np.asarray(centres, float), np.asarray(halves, float),
                     np.ones(M), np.arange(M) if index is None else index)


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
# ## 2. The smallest θ_merge that leaves κ_min cuboids
#
# Num(θ) is a step function: every merge step happens for θ_merge below its ratio. Walking the recorded steps
# gives Num for every θ at once. (The stand-in table of the notebook is used here; with a checkpoint, use its
# prediction instead.)

# %%
top = [[-0.2, 0.12, 0.0], [0.0, 0.12, 0.0], [0.2, 0.12, 0.0]]
legs = [[sx * 0.28, -0.08, sz * 0.17] for sx in (-1, 1) for sz in (-1, 1)]
centres = top + [[x, y + dy, z] for x, y, z in legs for dy in (-0.09, 0.09)]
halves = [[0.12, 0.025, 0.2]] * 3 + [[0.025, 0.09, 0.025]] * 8
prediction = box_set(centres, halves)
trace = merge_trace(prediction, 0.5, 0.01)
kappa_min = 7
# after the first k merges there are K - k cuboids; merge k happens for θ below the k-th ratio, provided every
# earlier ratio is above θ too (the sequence stops at the first ratio <= θ)
prefix_min = np.minimum.accumulate([s.ratio for s in trace.steps])
K = len(trace.initial)
need = K - kappa_min  # merges needed
theta = prefix_min[need - 1] - 1e-9 if need <= len(prefix_min) else None
print(f"{K} cuboids; κ_min = {kappa_min}: the largest θ_merge with Num <= κ_min is {theta:.4f}")
assert len(trace.at(theta)) <= kappa_min

# %% [markdown]
# ("Smallest θ with Num equal to κ_min" and "largest θ with Num at most κ_min" are the same step of Num(θ);
# any θ just below the ratio of the (K − κ_min)-th merge gives κ_min cuboids.)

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
