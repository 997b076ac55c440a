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
# # 09 · Downstream tasks: solutions
#
# Solutions to the exercises of `09_downstream_tasks`. Each cell runs on its own (it rebuilds what it needs).
#
# **Runtime** (measured on 2 CPU cores shared with other work, one torch thread: `docs/results/course_times.json`):
# learner mode 9 to 14 s, fast mode (`F2C_FAST=1`) 7 to 13 s.

# %% tags=["parameters"]
import os

FAST = os.environ.get("F2C_FAST", "0") == "1"

# %%
import numpy as np
import torch

from fine2coarse import course, geometry
from fine2coarse.config import Config
from fine2coarse.downstream import clustering, symmetry

cfg = Config()


def reference(category, index, num_points):
    r = course.reference_abstraction(category, index, num_points)  # the lesson's reference boxes
    return r["points"], r["names"], r["cuboids"], r["subtype"]


# %% [markdown]
# ## 1. θ_sym on the unit-diagonal frame
#
# Δ scales with the square of the length unit: on unit diagonal every Δ is 4× smaller than on diagonal 2, so the
# same absolute θ_sym lets parts through that differ by a few percent of the shape's size. On the chair, the seat
# and a solid back (both slabs of similar size) become one "symmetric" group.

# %%
pts, names, cub, _ = reference("chair", 0, 8192 if FAST else 16384)
for scale in (2.0, 1.0):
    res = symmetry.detect_symmetries(pts, cub, cfg.symmetry_threshold_for("chair"), cfg.eps_size, frame_scale=scale)
    print(f"frame_scale {scale}: {[[names[m] for m in g] for g in res.groups]}")

# %% [markdown]
# ## 2. The sampling floor of Δ
#
# For two independent uniform samplings of the same surface of area A with n points each, the squared distance of
# a point to its nearest neighbour in the other sample is about exponential with mean A / (πn) (a planar Poisson
# process), so Δ ≈ 2A / (πn) on the unit-diagonal frame (×4 on diagonal 2).

# %%
r = torch.tensor([[[1.0, 0, 0, 0]]], dtype=torch.float64)
t = torch.zeros(1, 1, 3, dtype=torch.float64)
s = torch.tensor([[[0.02, 0.15, 0.02]]], dtype=torch.float64)  # a chair leg on the unit-diagonal frame
area = float(geometry.surface_area(s))
g = torch.Generator().manual_seed(0)
for n in (128, 512, 2048) if FAST else (128, 256, 512, 1024, 2048, 4096):
    a = geometry.sample_surface(r, t, s, n, generator=g)[0, 0].numpy()
    b = geometry.sample_surface(r, t, s, n, generator=g)[0, 0].numpy()
    print(f"n={n:5d}: Δ = {symmetry.chamfer_squared(a, b):.2e}   2A/(πn) = {2 * area / (np.pi * n):.2e}")
# On diagonal 2 the floor is 4 * 2A / (πn); below θ_sym = 1e-3 it needs n > 8A / (π θ_sym).
top = 2 * (0.6 * 0.35)  # a table top of 0.6 x 0.35 on the unit-diagonal frame, both faces
print(f"table top (A = {top:.2f}): n > {8 * top / (np.pi * 1e-3):.0f} points inside its cuboid")

# %% [markdown]
# ## 3. Canonical cuboid parameters
#
# The reference boxes are oriented bounding boxes in principal-axis frames, already ordered by extent (thinnest
# axis first): a consistent description for most parts. Rewriting them with the rotation closest to the identity
# could make chair and table parts (nearly axis-aligned) agree better across shapes, but a part turned by about 45°
# (a swept wing) flips between two descriptions from shape to shape, and its quaternion entries, which are large
# next to t and s, then dominate the Euclidean distance. Measured once on 24 shapes per category (k = 3), the
# purity fell a little on the reference chairs (no gain) and by far on the airplanes: they lose most.

# %%
n = 9 if FAST else 24
for category in ("chair", "airplane"):
    shapes = [reference(category, i, 2000) for i in range(n)]
    sets, subtypes = [p[2] for p in shapes], [p[3] for p in shapes]
    for canonical in (False, True):
        c = clustering.cluster_shapes(sets, k=3, subtypes=subtypes, canonical=canonical)
        print(f"{category} canonical={canonical}: purity {c.purity:.3f}  adjusted Rand {c.adjusted_rand:.3f}")

# %% [markdown]
# ## Implement it: ★★ the co-segmentation vote
#
# The answer, run through the lesson's checker cell (every case must agree with `vote_index_labels`).

# %%
from fine2coarse.course import check_exercise, random_labelled_shapes
from fine2coarse.downstream import cosegmentation


def my_vote(train, part_names):
    votes = {}  # global index -> (L,) vote counts
    for sh in train:
        ok = sh.labels >= 0
        owner = cosegmentation.nearest_cuboid(sh.points[ok], sh.cuboids)  # each labelled point's cuboid position
        for label, m in zip(sh.labels[ok], owner):
            votes.setdefault(int(sh.cuboids.index[m]), np.zeros(len(part_names), dtype=np.int64))[label] += 1
    return {key: int(np.argmax(v)) for key, v in votes.items()}  # argmax: ties to the smaller label id


rng = np.random.default_rng(9)
vote_cases = [(random_labelled_shapes(rng, n), ["seat", "back", "leg"]) for n in (1, 3, 6)]
assert check_exercise(my_vote, lambda train, names: cosegmentation.vote_index_labels(train, names).label_of_key,
                      vote_cases, name="my_vote")
