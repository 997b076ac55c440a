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
# # 05b · Tokens and pruning: solutions
#
# Solutions to the implement-it exercises and the exercises of `05b_tokens_and_pruning`. Each section runs on its
# own.
#
# **Runtime** (measured on 2 CPU cores shared with other work, one torch thread: `docs/results/course_times.json`):
# learner mode 3 to 5 s, fast mode (`F2C_FAST=1`) 3 to 9 s.

# %% tags=["parameters"]
import os

FAST = os.environ.get("F2C_FAST", "0") == "1"
CATEGORY = "chair"

# %%
import copy

import torch

from fine2coarse import course
from fine2coarse.config import preset
from fine2coarse.course import check_exercise
from fine2coarse.model import build_model, count_parameters
from fine2coarse.train import prune_decision
from fine2coarse.transformer import ViT

_ = torch.set_grad_enabled(False)

# %% [markdown]
# ## Implement it: ★ the pruning rule
#
# The threshold first; when fewer than κ_min survive it, a stable sort by max γ (descending) picks the κ_min that
# stay, so that of equal γ the lower position wins.

# %%
def my_prune_decision(max_gamma, threshold, kappa_min):
    M = max_gamma.numel()
    if M <= kappa_min:
        return torch.ones(M, dtype=torch.bool)
    keep = max_gamma >= threshold
    if int(keep.sum()) < kappa_min:
        keep = torch.zeros(M, dtype=torch.bool)
        keep[torch.sort(max_gamma, descending=True, stable=True).indices[:kappa_min]] = True
    return keep


gen = torch.Generator().manual_seed(5)
prune_cases = [(torch.rand(m, generator=gen) ** p, 0.01, k) for m, p, k in ((16, 1, 4), (16, 8, 4), (32, 20, 8),
                                                                              (6, 3, 8), (12, 50, 3))]
prune_cases.append((torch.tensor([0.5, 0.001, 0.3, 0.3, 0.3, 0.002]), 0.4, 3))  # ties at the cut
assert check_exercise(lambda g, t, k: my_prune_decision(g, t, k).double(),
                      lambda g, t, k: prune_decision(g, t, k).double(), prune_cases, name="my_prune_decision")
# the threshold alone, without the κ_min floor, differs where fewer than κ_min latents pass it: the checker says so
assert not check_exercise(lambda g, t, k: (g >= t).double(), lambda g, t, k: prune_decision(g, t, k).double(),
                          prune_cases, name="threshold alone")

# %% [markdown]
# ## Implement it: ★★ parameters by hand
#
# With head width d = D // H and inner width I = d·H, MLP hidden width h = round(D · mlp_ratio):
#
# * attention: qkv weight 3·D·I (no bias), q and v biases 2·I, output projection I·D + D;
# * MLP: D·h + h + h·D + D;
# * two LayerNorms per block: 2 · 2D; and one final LayerNorm per ViT: 2D (none with 0 layers).
#
# block = 3DI + 2I + ID + D + 2Dh + h + D + 4D, ViT = layers · block + 2D.

# %%
def my_vit_parameters(D, heads, mlp_ratio, layers):
    d = max(1, D // heads)
    inner = d * heads
    h = int(round(D * mlp_ratio))
    attention = 3 * D * inner + 2 * inner + inner * D + D
    mlp = D * h + h + h * D + D
    block = attention + mlp + 4 * D
    return layers * block + (2 * D if layers > 0 else 0)


vit_cases = [(64, 4, 2.0, 2), (128, 8, 4.0, 6), (96, 6, 2.0, 1), (80, 8, 1.5, 3), (48, 5, 3.0, 0)]
assert check_exercise(my_vit_parameters, lambda D, H, r, n: count_parameters(ViT(D, n, H, r)), vit_cases,
                      name="my_vit_parameters")

# %% [markdown]
# ## Exercise 1 (★): where pruning starts to hurt
#
# Keep the n latents of largest max γ over a few test shapes, for every n, and measure the largest move of a kept
# cuboid's centre (the lesson's `prune_to`). The shipped network was pruned in training down to the latents it uses
# (as many as it has cuboids with γ > 0.5): every latent dropped here held a part, so dropping even one moves the
# others by a few percent of the diagonal, and no n below the active count keeps them in place. In training, pruning
# only drops latents whose γ stayed below the threshold on every shape: tokens the others hardly attended to.

# %%
model, cfg, meta, trained = course.lesson_network(course.checkpoints_dir(), CATEGORY)
item, record, X, labels, part_names, ds = course.lesson_shape(course.shapes_dir(), CATEGORY, 0, cfg)
full = model(X)
M = int(model.active.sum())
batch = torch.stack([ds[i]["surface_points"] for i in range(min(4, len(ds)))])
by_gamma = torch.argsort(model(batch)["existence"].max(0).values, descending=True)
existing = int((full["existence"][0] > 0.5).sum())
smallest = None
for n in range(M, 0, -1):
    keep = torch.zeros(M, dtype=torch.bool)
    keep[by_gamma[:n]] = True
    net = copy.deepcopy(model)
    net.prune(keep)
    moved = float((net(X)["translation"][0] - full["translation"][0, torch.nonzero(keep).squeeze(-1)])
                  .norm(dim=-1).max())
    print(f"{n:3d} latents kept: largest move of a kept centre {moved:.4f}")
    if moved < 0.01:
        smallest = n
print(f"smallest n with every move below 1 % of the diagonal: {smallest}; cuboids with γ > 0.5: {existing}; "
      f"κ_min = {cfg.kappa_min_for(CATEGORY)}")

# %% [markdown]
# ## Exercise 2 (★★): parameters at the paper's size
#
# The two ViTs hold most of the network's parameters; their share grows with D, because a block grows with D²
# while the encoder's PointNet and the heads grow more slowly.

# %%
for D in (64, 128, 256):
    c = preset("paper").replace(width=D)
    m = build_model(c)
    vits = sum(my_vit_parameters(c.width, c.heads, c.mlp_ratio, n) for n in (c.encoder_layers, c.decoder_layers))
    assert vits == count_parameters(m.vit1) + count_parameters(m.vit2)
    print(f"paper preset, D = {D}: the two ViTs {vits:,} of {count_parameters(m):,} parameters "
          f"({100 * vits / count_parameters(m):.1f} %)")
