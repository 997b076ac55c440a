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
# # 05 · The architecture: solutions
#
# Solutions to the exercises of `05_architecture`. Each section runs on its own.
#
# **Runtime** (measured on 2 CPU cores shared with other work, one torch thread: `docs/results/course_times.json`):
# learner mode 3 to 8 s, fast mode (`F2C_FAST=1`) 3 to 7 s.

# %% tags=["parameters"]
import os

FAST = os.environ.get("F2C_FAST", "0") == "1"  # tests set F2C_FAST=1: fewer shapes
CATEGORY = "chair"
DATA = None  # None: the bundled data_samples/shapes
CHECKPOINTS = None  # None: the shipped data_samples/checkpoints
SHAPES = 3 if FAST else 8                       # test shapes averaged in exercise 1

# %%
from fine2coarse import course  # every path through the package, whatever folder the kernel starts in

DATA = course.resolve(DATA, course.shapes_dir())
CHECKPOINTS = course.resolve(CHECKPOINTS, course.checkpoints_dir())

# %%
import copy
from pathlib import Path

import numpy as np
import torch

from fine2coarse.checkpoints import load_model
from fine2coarse.config import preset
from fine2coarse.data.dataset import ShapeDataset
from fine2coarse.encoder import furthest_point_sampling, gather_points, k_nearest_neighbours
from fine2coarse.model import build_model

_ = torch.set_grad_enabled(False)

# %% [markdown]
# ## 1. Patch coverage
#
# A point is covered when it is among the K nearest neighbours of at least one of the N centres. We average over a
# few test shapes.

# %%
def uncovered_fraction(points, n, k):
    """points (1, P, 3) -> the fraction of points in none of the n FPS patches of k neighbours."""
    centres = gather_points(points, furthest_point_sampling(points, n))
    nbr = k_nearest_neighbours(centres, points, k)
    covered = torch.zeros(points.shape[1], dtype=torch.bool)
    covered[nbr.reshape(-1)] = True
    return 1.0 - float(covered.double().mean())


def clouds(num_points):
    ds = ShapeDataset(DATA, split="test", category=CATEGORY, num_points=num_points, num_volume_points=16, train=False)
    return [ds[i]["surface_points"][None] for i in range(min(SHAPES, len(ds)))]


paper, cpu = preset("paper"), preset("cpu")
paper_clouds, cpu_clouds = clouds(paper.num_points), clouds(cpu.num_points)
for name, c, cl in (("paper", paper, paper_clouds), ("cpu", cpu, cpu_clouds)):
    u = np.mean([uncovered_fraction(x, c.num_centres, c.num_neighbours) for x in cl])
    print(f"{name:5s} N = {c.num_centres:3d}, K = {c.num_neighbours:2d}, P = {c.num_points}: "
          f"{100 * u:.1f} % of the points in no patch")

for k in range(cpu.num_neighbours, 4 * cpu.num_neighbours + 1, 4):
    u = np.mean([uncovered_fraction(x, cpu.num_centres, k) for x in cpu_clouds])
    print(f"cpu preset with K = {k}: {100 * u:.2f} % uncovered")
    if u <= 0.01:
        print(f"→ K = {k} covers 99 % of the points (N·K = {cpu.num_centres * k} slots for {cpu.num_points} points)")
        break

# %% [markdown]
# With N·K equal to the number of points (the `cpu` preset) the overlaps between patches leave a good share of
# points out; the paper's N·K = 2P covers nearly all. Points left out still matter for the losses (they are
# compared with the cuboids); the encoder only never sees them.

# %% [markdown]
# ## 2. Order does not matter
#
# *Input points.* FPS starts at the point furthest from the centroid (in evaluation) and always picks the furthest
# remaining point, the K nearest neighbours are a set, and the PointNet takes a max over them: none of this depends
# on the order of the points (up to exact ties in distance), so the cuboids are the same.
#
# *Cuboid latents.* The ViT has no positional encoding: permuting its input tokens permutes its outputs the same way
# (self-attention is permutation-equivariant). Permuting the rows of `model.latents` therefore permutes the cuboids:
# the cuboid belongs to the latent *vector*, whatever row it sits in.

# %%
ckpt = Path(CHECKPOINTS) / f"{CATEGORY}.pt"
if ckpt.is_file():
    model, cfg, _ = load_model(ckpt)
else:
    cfg = preset("cpu")
    torch.manual_seed(cfg.seed)
    model = build_model(cfg).eval()
    print("no checkpoint: an untrained cpu-preset network (the argument does not need trained weights)")
ds = ShapeDataset(DATA, split="test", category=CATEGORY, num_points=cfg.num_points, num_volume_points=16, train=False)
X = ds[0]["surface_points"][None]
base = model(X)

shuffled = X[:, torch.randperm(X.shape[1], generator=torch.Generator().manual_seed(0))]
again = model(shuffled)
print("shuffled points, largest change of t, s, γ:",
      max(float((again[k] - base[k]).abs().max()) for k in ("translation", "half_size", "existence")))

M = int(model.active.sum())
perm = torch.randperm(M, generator=torch.Generator().manual_seed(1))
permuted = copy.deepcopy(model)
active = permuted.active_index()
permuted.latents[active] = model.latents[active[perm]]  # row active[i] now holds the latent of active[perm[i]]
out = permuted(X)
print("permuted latents: output i = old output perm[i]:",
      all(torch.allclose(out[k][0], base[k][0, perm], atol=1e-5) for k in ("translation", "half_size", "existence")))
