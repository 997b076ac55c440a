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
# # 04 · The loss terms — solutions
#
# **Runtime** (measured on 2 CPU cores shared with other work, one torch thread: `docs/results/course_times.json`):
# learner mode 5 to 9 s, fast mode (`F2C_FAST=1`) 3 to 8 s.

# %% tags=["parameters"]
import os

FAST = os.environ.get("F2C_FAST", "0") == "1"
DATA = None  # None: the bundled data_samples/shapes
CATEGORY = "chair"

# %%

import numpy as np
import torch

from fine2coarse import course, geometry, losses
from fine2coarse.data.dataset import ShapeDataset

DATA = course.resolve(DATA, course.shapes_dir())
ds = ShapeDataset(DATA, split="test", num_points=2048, num_volume_points=2048, train=False, category=CATEGORY)
XS, XV = ds[0]["surface_points"][None].double(), ds[0]["volume_points"][None].double()
q1 = torch.tensor([[[1.0, 0, 0, 0]]], dtype=torch.float64)


def terms(t, s, alpha, beta, size_mode="raw", J=512):
    """The lesson's terms: S_m raw (area / volume itself, the lesson's and the paper preset's default)."""
    t = torch.as_tensor(t, dtype=torch.float64).reshape(1, 1, 3)
    s = torch.as_tensor(s, dtype=torch.float64).reshape(1, 1, 3)
    g, gens = torch.ones(1, 1, dtype=torch.float64), [torch.Generator().manual_seed(0)]
    surf = losses.reconstruction_term("surf", q1, t, s, g, XS, J, alpha, beta, "analytic", size_mode, gens)
    vol = losses.reconstruction_term("vol", q1, t, s, g, XV, J, alpha, beta, "analytic", size_mode, gens)
    return surf, vol


lo, hi = XS[0].min(0).values, XS[0].max(0).values
centre, half = (lo + hi) / 2, (hi - lo) / 2

# %% [markdown]
# ## 1. α and β move the best size (★★)
#
# The four unweighted terms are computed once per scale f (S_m raw: the area for L_surf, the volume for L_vol; the
# same seeded samples for every f); each (α, β) only reweighs them, L_rec(f) = λ_surf (α P→X_surf + β X→P_surf) +
# λ_vol (α P→X_vol + β X→P_vol) with the paper's λ_surf = 1, λ_vol = 10.

# %%
from fine2coarse.config import preset

paper = preset("paper")
scales = np.round(np.arange(0.3, 1.3001, 0.005), 3)
parts = []
for f in scales:
    surf, vol = terms(centre, half * f, 1.0, 1.0)  # α = β = 1: the unweighted terms
    parts.append([surf["p_to_x"].item(), surf["x_to_p"].item(), vol["p_to_x"].item(), vol["x_to_p"].item()])
parts = np.array(parts)  # (F, 4): surf P→X, surf X→P, vol P→X, vol X→P
best = {}
for a, b in ((1.2, 0.8), (1.0, 1.0), (0.8, 1.2)):
    L = paper.lambda_surf * (a * parts[:, 0] + b * parts[:, 1]) + paper.lambda_vol * (a * parts[:, 2] + b * parts[:, 3])
    best[(a, b)] = scales[int(np.argmin(L))]
    print(f"α = {a}, β = {b}: the best cuboid is the bounding box scaled by f = {best[(a, b)]:.3f} (L_rec {L.min():.4f})")
assert best[(1.2, 0.8)] < best[(1.0, 1.0)] < best[(0.8, 1.2)]  # a larger α shrinks the best cuboid
k1, k15 = int(np.argmin(np.abs(scales - 1.0))), int(np.argmin(np.abs(scales - 1.3)))
growth = parts[k15] - parts[k1]
print("growth of the four terms from f = 1 to 1.3:",
      ", ".join(f"{k} {v:+.4f}" for k, v in zip(("surf P→X", "surf X→P", "vol P→X", "vol X→P"), growth)))
assert parts[k1, 3] == 0.0 and parts[k15, 3] == 0.0  # X_V stays inside a box at least as large as the bounding box
assert int(np.argmax(growth)) == 0  # surf P→X dominates past the shape

# %% [markdown]
# A larger α (the weight of P→X: samples on the cuboid must lie near the shape) **shrinks** the best cuboid, a
# larger β (X→P: every point of the shape must lie near a cuboid) **grows** it: a one-box abstraction of a chair
# trades empty space inside the box (P→X) against points outside it (X→P), and α : β sets the exchange rate. The
# effect is a few percent of the size here because λ_vol weighs the volume terms ten times, and vol X→P falls to 0
# as soon as the box contains X_V. Past the shape (f > 1) vol X→P stays exactly 0 and **surf P→X dominates**: it is
# an integral over the box's surface (S_m = the area grows with the square of f) of a mean distance that also grows.
# P→X is what stops a cuboid from growing past the shape, for every α > 0.

# %% [markdown]
# ## 2. Raw versus normalised S_m
#
# With a single cuboid, normalised S_m = 1, so P→X is the plain mean sample distance. With `raw`, S_m is the
# cuboid's volume (8 s_x s_y s_z), so P→X becomes an integral over the cuboid: the mean distance times the volume.

# %%
_, vol_n = terms(centre, half, 1.2, 0.8, "normalized")
_, vol_r = terms(centre, half, 1.2, 0.8, "raw")
V = geometry.volume(half).item()
print(f"normalised {vol_n['p_to_x'].item():.5f}   raw {vol_r['p_to_x'].item():.5f}   normalised × volume {vol_n['p_to_x'].item() * V:.5f}")
assert np.isclose(vol_r["p_to_x"].item(), vol_n["p_to_x"].item() * V)

# %% [markdown]
# ## 3. Existence in Eq. 3
#
# With γ = (1, 0) the second cuboid has weight 0 and the product after the first existing cuboid is 0, so the second
# cannot matter. With γ = (0, 0) every weight is 0: "no cuboid exists" has probability 1 and costs nothing.

# %%
d = torch.rand(1, 5, 2, dtype=torch.float64)
only_first = losses.points_to_primitives(d[..., :1], torch.tensor([[1.0]], dtype=torch.float64))
both = losses.points_to_primitives(d, torch.tensor([[1.0, 0.0]], dtype=torch.float64))
none = losses.points_to_primitives(d, torch.tensor([[0.0, 0.0]], dtype=torch.float64))
print(only_first.item(), both.item(), none.item())
assert np.isclose(only_first.item(), both.item()) and none.item() == 0.0

# %% [markdown]
# ## Implement it: ★ Eq. 1, ★★ Eq. 3 and ★★ the L_abs targets
#
# The answers, run through the lesson's checker cells (every case must agree with `fine2coarse.losses`).

# %%
from scipy.spatial import cKDTree

from fine2coarse.course import check_exercise


def my_primitives_to_points(prim_points, points, gamma, size):
    B, M, J, _ = prim_points.shape
    # Δ_j^m (Eq. 2): distance of every sample to its nearest target point, one k-d tree per shape
    delta = np.stack([cKDTree(points[b]).query(prim_points[b].reshape(-1, 3))[0].reshape(M, J) for b in range(B)])
    return (size / J * delta.sum(-1) * gamma).sum(-1)


def my_points_to_primitives(prim_dist, gamma):
    order = np.argsort(prim_dist, axis=-1, kind="stable")               # (B, N, M): k-th closest cuboid
    d = np.take_along_axis(prim_dist, order, -1)
    g = np.take_along_axis(np.broadcast_to(gamma[:, None, :], prim_dist.shape), order, -1)
    # Π_{j<k}(1 − γ_(j)): an exclusive cumulative product (1 for the closest cuboid)
    none_closer = np.concatenate([np.ones_like(g[..., :1]), np.cumprod(1 - g, -1)[..., :-1]], -1)
    return (d * g * none_closer).sum(-1).mean(-1)


def my_abstraction_targets(logits, count):
    order = np.argsort(-logits, axis=-1, kind="stable")  # descending; equal logits keep the lower position first
    t = np.zeros_like(logits)
    np.put_along_axis(t, order[:, :max(0, min(count, logits.shape[1]))], 1.0, -1)
    return t


def torch_fn(fn):
    """The package's torch function on numpy float64 arrays (ints pass through), the result as numpy."""
    return lambda *a: fn(*[torch.from_numpy(x) if isinstance(x, np.ndarray) else x for x in a]).numpy()


rng = np.random.default_rng(4)
cases = [(rng.normal(size=(B, M, J, 3)), rng.normal(size=(B, N, 3)), rng.uniform(0, 1, (B, M)),
          rng.uniform(0.1, 2, (B, M))) for B, M, J, N in ((1, 1, 5, 7), (2, 4, 16, 50), (3, 9, 8, 120))]
assert check_exercise(my_primitives_to_points, torch_fn(losses.primitives_to_points), cases,
                      name="my_primitives_to_points")
cases = [(rng.uniform(0, 1, (B, N, M)), rng.uniform(0, 1, (B, M))) for B, N, M in ((1, 5, 1), (2, 40, 6), (3, 64, 12))]
cases.append((np.round(rng.uniform(0, 1, (2, 30, 5)), 1), np.array([[1, 0, 0.5, 0.5, 1], [0, 0, 0, 0, 0.9]])))
assert check_exercise(my_points_to_primitives, torch_fn(losses.points_to_primitives), cases,
                      name="my_points_to_primitives")
cases = [(rng.normal(size=(B, M)), k) for B, M, k in ((1, 5, 2), (4, 16, 7), (3, 128, 10))]
cases += [(np.round(rng.normal(size=(3, 12)), 0), 5), (rng.normal(size=(2, 6)), 0), (rng.normal(size=(2, 6)), 9)]
assert check_exercise(my_abstraction_targets, torch_fn(losses.abstraction_targets), cases,
                      name="my_abstraction_targets")
