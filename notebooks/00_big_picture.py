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
# # 00 · The big picture: learning fine-to-coarse cuboid abstractions
#
# **What you will understand.** What the paper "Learning Fine-to-Coarse Cuboid Shape Abstraction" (Kobsik et al.)
# does, in one picture; the letters the whole course uses; what you need before you start; and which lesson teaches
# which section of the paper.
#
# **What it builds on.** Nothing. Start here.
#
# **Paper.** The abstract and the introduction: *"We introduce a novel fine-to-coarse unsupervised learning approach
# to abstract collections of 3D shapes. Our architectural design allows us to reduce the number of primitives from
# hundreds (fine reconstruction) to only a few (coarse abstraction) during training."*
#
# **Runtime** (measured on 2 CPU cores shared with other work, one torch thread: `docs/results/course_times.json`):
# learner mode 10 to 15 s, fast mode (`F2C_FAST=1`) 9 to 13 s.

# %% tags=["parameters"]
import os

FAST = os.environ.get("F2C_FAST", "0") == "1"  # tests set F2C_FAST=1: fewer shapes in the picture
SHAPES_PER_CATEGORY = 1 if FAST else 2         # test shapes drawn per category

# %%
import numpy as np
import pyvista as pv

from fine2coarse import course, vis
from fine2coarse.abstraction import abstract_batch
from fine2coarse.checkpoints import load_model
from fine2coarse.config import CATEGORIES
from fine2coarse.data.dataset import PreparedDataset
from fine2coarse.snapshots import load_snapshots

DATA = course.shapes_dir()
print("bundled shapes:", DATA, "\nshipped checkpoints:", course.checkpoints_dir())

# %% [markdown]
# ## The paper in one picture
#
# A network looks at a shape's surface point cloud X_S and predicts a set of cuboids, each with an existence
# probability γ. Training starts with many cuboids (κ_max) that *reconstruct* the shape, and a target function Γ(φ)
# lowers the number of cuboids allowed to exist as training progresses, until a few (κ_min) remain: a coarse
# *abstraction*. Because every cuboid comes from a fixed learnable latent l_c^m, the same latent (drawn in the same
# colour) covers the same part in every shape of a collection.
#
# First row below: one test shape of the chair collection during training, from the snapshots recorded while the
# shipped checkpoint trained from fine to coarse (its first stage: the cpu preset on the procedural variety corpus,
# 10000 steps = 78 epochs of 512 shapes; a second stage then held Γ at κ_min for 20000 more steps, 156 epochs,
# notebook 06). Second row: the final abstraction of test shapes of all four collections, from the shipped
# checkpoints (cpu preset), merged at the paper's θ_merge (the demo's result; `fine2coarse demo` writes the same
# pictures and the table of notebook 08).

# %%
source, frames = load_snapshots(course.checkpoints_dir() / "chair.snapshots.json")
picks = [frames[i] for i in np.unique(np.linspace(0, len(frames) - 1, 4).round().astype(int))]
prepared = PreparedDataset(DATA)
snap_record = next(r for r in prepared.records() if r["source"] == source)
snap_points = prepared.load(snap_record)["surface_points"][::4]

pl = pv.Plotter(shape=(1, len(picks)), window_size=(260 * len(picks), 260), off_screen=pv.OFF_SCREEN, border=False)
for k, (epoch, count, cs) in enumerate(picks):
    pl.subplot(0, k)
    kept = cs.existing()
    vis.cuboid_plotter(kept, points=snap_points, point_size=1.5, plotter=pl, opacity=0.9,
                       title=f"epoch {epoch}: Gamma {count}, {len(kept)} cuboids")
pl.show()

# %% [markdown]
# **Slide through training yourself.** Every snapshot the training recorded, one slider step each: the count of
# cuboids with γ > 0.5 follows Γ(φ) down, and the cuboids grow from many small boxes that trace the surface
# (reconstruction) to a few boxes that stand for parts (abstraction). Under `make lab` the view is live: turn it with
# the mouse while you slide.

# %%
def draw_snapshot(plotter, snapshot):
    epoch, count, cs = frames[snapshot]
    kept = cs.existing()
    vis.cuboid_plotter(kept, points=snap_points, point_size=1.5, plotter=plotter, opacity=0.9)
    return f"epoch {epoch}: Γ = {count}, {len(kept)} cuboids with γ > 0.5 (of {len(cs)} active latents)"


training_view = vis.live_scene(draw_snapshot, snapshot=vis.int_slider("snapshot", 0, len(frames) - 1, 0),
                               title=f"{source}: the shipped chair network while it trained", window_size=(520, 420))
training_view

# %%
# What a slider move does, on a second, hidden copy (your slider above stays where you put it): the last snapshot
# holds fewer cuboids than the first, and the picture changes with them.
probe = vis.live_scene(draw_snapshot, snapshot=vis.int_slider("snapshot", 0, len(frames) - 1, 0), live=False)
first_png, first_text = probe.pngs[0], probe.text
probe.set(snapshot=len(frames) - 1)
assert probe.pngs[0] != first_png and len(frames[-1][2].existing()) < len(frames[0][2].existing())
print(first_text, "\n" + probe.text)

# %%
tiles = []
for category in CATEGORIES:
    model, cfg, _ = load_model(course.checkpoint(category))
    records = prepared.records(split="test", category=category)[:SHAPES_PER_CATEGORY]
    shapes = [prepared.load(r) for r in records]
    for shape, ab in zip(shapes, abstract_batch(model, cfg, shapes, category=category)):  # the pipeline of 07
        tiles.append((shape, ab.merged))

pl = pv.Plotter(shape=(2, len(tiles)), window_size=(220 * len(tiles), 440), off_screen=pv.OFF_SCREEN, border=False)
for k, (shape, merged) in enumerate(tiles):
    pl.subplot(0, k)
    vis.add_points(pl, shape["surface_points"][::2], scalars=shape["surface_labels"][::2], cmap="tab10", clim=[0, 9],
                   size=2)
    pl.add_text(shape["source"].split("/")[-1], font_size=7)
    vis.y_up(pl)
    pl.subplot(1, k)
    vis.cuboid_plotter(merged, plotter=pl, title=f"{len(merged)} cuboids")
pl.show()
assert all(1 <= len(m) <= 16 for _, m in tiles), "every abstraction keeps a handful of cuboids"

# %% [markdown]
# Top of the second row: the input X_S coloured by its ground-truth parts (which the network never sees); bottom: the
# cuboids, coloured by latent. No labels, no supervision by parts: the cuboids follow the parts because a few boxes
# must reconstruct surface and volume (the losses of notebook 04), and the same latent lands on the same part because
# the latents are shared by the whole collection.

# %% [markdown]
# ## Notation: one alphabet for the whole course
#
# | symbol | meaning | in code |
# |---|---|---|
# | B | batch: shapes processed together | first tensor dimension |
# | N | points of a point cloud (X_S, X_V); in notebook 05 also the N furthest-point-sampled centres (shape tokens) | `num_points`, `num_centres` |
# | C | a cuboid C_m, or the predicted set {C_m}; Ĉ the merged set (07) | `CuboidSet` |
# | M | number of (active) cuboids / cuboid latents | `model.active.sum()` |
# | J | samples drawn on (or in) each cuboid, J ∝ 1/M (04, 06) | `losses.samples_per_cuboid` |
# | r, t, s | a cuboid's unit quaternion rotation (w, x, y, z), translation, half sizes | `rotation`, `translation`, `half_size` |
# | γ | existence probability of a cuboid, γ = σ(logit) ∈ [0, 1]; a cuboid "exists" when γ > 0.5 | `existence` |
# | Γ(φ) | target number of cuboids at training progress φ = epoch / epoch_max (01) | `schedules.target_count` |
# | κ_max, κ_min | number of cuboid latents at the start; number Γ ends at (01) | `kappa_max`, `kappa_min` |
# | l_c, f_l, f_g, f_c | cuboid latents; local, global and cuboid features (05) | `Fine2CoarseNet` |
# | X_S, X_V | surface and volume point clouds of a shape; P_S, P_V the cuboids' samples (04) | `surface_points`, `volume_points` |
# | α, β, λ_vol, λ_surf, λ_abs | the loss weights (04) | `cfg.alpha`, ... |
# | θ_merge, ε_size, V^ratio | merging threshold, size enlargement, volume ratio (07) | `merge_threshold`, `eps_size` |
# | θ_sym | symmetry threshold on the registered Chamfer distance (09) | `symmetry_threshold` |
#
# Tensor shapes in docstrings use the same letters: points (B, N, 3), cuboid samples (B, M, J, 3), γ (B, M).

# %% [markdown]
# ## Prerequisites
#
# - **Python and numpy**: arrays, broadcasting, indexing. **PyTorch**: tensors, `nn.Module`, autograd, an optimiser
#   step (notebooks 04–06 read real training code).
# - **Linear algebra**: rotations as matrices and unit quaternions, orthogonal matrices and the SVD (02, 07, 09).
# - **Geometry**: point clouds, Chamfer distance, bounding boxes, inside tests (02, 03, 08).
# - **Machine learning**: binary cross-entropy, transformers and self-attention at the level of "Attention is all
#   you need" / ViT (05), k-means (09).
# - Nothing about shape abstraction itself: the course builds that up from the paper.

# %% [markdown]
# ## The course, lesson by lesson, against the paper
#
# | lesson | what it teaches | paper section |
# |---|---|---|
# | 00 big picture | the method in one picture, notation, this map | Abstract, Introduction |
# | 01 target functions | Γ(φ): linear, exp, cosine, half-cos; the integer count | Loss Formulation → Abstraction loss; Ablation (target functions, Eq. of Γ) |
# | 02 cuboids and sampling | r, t, s; corners, volume, area; surface / volume samples; exact distances | Cuboid Shape Abstraction (parametrisation) |
# | 03 shape collections | the part-labelled collections, X_S and X_V, preparing meshes | Experimental Evaluation → Datasets |
# | 04 loss terms | Eqs. 1–4, S_m, L_surf, L_vol, L_abs, the final loss | Loss Formulation; Ablation (L_surf only / L_vol only) |
# | 05 architecture | FPS + KNN + PointNet, the two ViTs, the latents l_c, attention, the heads | Architecture Design |
# | 05b tokens and pruning | tokens and parameters per block, the architecture ablations, pruning latents | Architecture Design; Hyper-Parameters; Ablation (architecture) |
# | 06 cpu training | one run from fine to coarse: Γ(φ), J ∝ 1/M, pruning; the fixed-count baseline | Loss Formulation; Hyper-Parameters; Ablation (λ_abs) |
# | 07 merging | V^ratio, ε_size, the greedy merge and ancestors; the θ_merge sweep | Merging primitives; Ablation (Table ablation_merge) |
# | 08 evaluation | CD, IoU, Num; the paper's reconstruction table beside ours; baselines | Structured Shape Reconstruction (Table reconstruction) |
# | 09 downstream tasks | co-segmentation by voting, clustering, retrieval, partial symmetry (ICP, θ_sym) | Shape Co-Segmentation; Clustering and Retrieval; Partial Symmetry Detection |
# | 10 your own meshes | preparing, abstracting and training on a folder of meshes | Limitations and Future Work (axis-aligned data) |
# | 11 structure | what IoU misses (F-score, stray cuboids, uncovered surface), re-seating cuboids, one network for every category | beyond the paper (its metrics: Structured Shape Reconstruction) |

# %% [markdown]
# ## Departures from the paper
#
# This lesson's own: its pictures come from the shipped networks, the cpu preset trained in two stages (the second
# holds Γ at κ_min, which the paper does not do; 06), not from the paper's GPU-sized networks.
# Where fine2coarse departs from or adds to the paper, the lesson says so: the exact X→P distance and the mean over
# points in Eq. 3 (04), the cpu preset's choices: a smaller network, λ_abs = 0.03, Γ falling over the first half
# of training, larger random latents, κ_min = 8 for chairs (06), the fixed-count baseline (06, 08), the minimal
# box for V^ratio, ε_size added to the half sizes and the surplus cuboids discarded at inference (07), the CD
# convention and test-time refinement (08), reflection-allowing ICP, the scale of θ_sym and the sampling-floor
# correction (09), the structure measures and moves and the network for every category (11).

# %% [markdown]
# ## Summary
#
# - The network predicts cuboids (r, t, s, γ) from a surface point cloud; Γ(φ) lowers their number during training
#   from κ_max (reconstruction) to κ_min (abstraction).
# - The losses reconstruct surface *and* volume (L_surf, L_vol) and ask for Γ(φ) existing cuboids (L_abs); merging
#   after inference removes redundant pairs.
# - Shared latents make the abstraction consistent across a collection, which the downstream tasks (09) use.
#
# ## Exercises
#
# 1. ★ In the first row, how many cuboids exist at each snapshot, and how does that compare with Γ? (The titles say;
#    notebook 06 explains the gap.)
# 2. ★ Which colours (latents) appear in both chairs of the second row, and on which parts?
#
# (Short answers: at every snapshot the count equals Γ: 32 at epoch 0, 11 at epoch 26, then κ_min = 8 from epoch 51
# on. The snapshot of epoch 0 is taken at its end, after 128 steps on the 512 shapes of the variety corpus; averaged
# over that first epoch's batches only 28.6 of 32 existed, because the freshly initialised γ start near 0.5. The same
# latents cover the seat, the back and the legs in both chairs. Notebooks 06 and 09 measure both.)
