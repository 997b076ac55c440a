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
# # 07 · Merging primitives: from the network's cuboids to the abstraction Ĉ
#
# **What you will understand.** Why a trained network still predicts redundant cuboids, how the volume ratio
# V^ratio detects cuboids that overlap or touch, how the greedy merge turns the predicted set C into the abstraction
# Ĉ, what ε_size is for, and how the *ancestor bit masks* remember which predicted cuboids became one.
# A θ_merge slider re-merges a real prediction live while Num, CD and IoU update.
#
# **What it builds on.** 02 (cuboids as (r, t, s), their volume, corners and oriented bounding boxes), 05/06 (the
# network and a trained checkpoint). The metrics (CD, IoU) are explained in 08; here we only watch them move.
#
# **Paper.** Section *Merging primitives* (the equation of V^ratio_ij) and the merge ablation (Table
# "ablation_merge": Num, CD and IoU for θ_merge = 1.0 … 1.5 and without merging).
#
# The two training objectives pull apart: L_rec likes many cuboids, L_abs few. Where a part is round (a table's
# round top, an airplane's body) two cuboids often overlap, one turned by 45° about the other. Both exist (γ > 0.5),
# but for the *abstraction* they are one part. Merging cleans this up after inference.

# %% tags=["parameters"]
import os

FAST = os.environ.get("F2C_FAST", "0") == "1"  # tests set F2C_FAST=1: fewer shapes in the sweep
CATEGORY = "chair"                              # which category's checkpoint and test shapes to use
DATA = "../data_samples"                        # prepared dataset folder(s) (fine2coarse prepare)
CHECKPOINTS = "../data_samples/checkpoints"     # trained checkpoints (make checkpoints)
SWEEP_SHAPES = 3 if FAST else 20                # shapes averaged in the θ_merge sweep

# %%
from pathlib import Path

import numpy as np
import pyvista as pv
import torch

from fine2coarse import grid, viz
from fine2coarse.config import Config
from fine2coarse.cuboids import CuboidSet
from fine2coarse.merge import merge_cuboids, merge_trace, pair_ratios
from fine2coarse.metrics import grid_occupancy, sample_cuboid_surfaces, shape_metrics

cfg = Config()
print(f"paper defaults: θ_merge per category {cfg.merge_threshold}, ε_size = {cfg.eps_size}")

# %% [markdown]
# ## The volume ratio
#
# For two cuboids C_i, C_j with volumes V(C_i), V(C_j) and the oriented bounding box BB_ij of both,
#
# $$ V^{ratio}_{ij} = \frac{V(C_i) + V(C_j)}{V(BB_{ij})}. $$
#
# * two cuboids that **touch along a face** fill their bounding box exactly: V^ratio = 1;
# * two that **overlap along an axis** count the overlap twice: V^ratio > 1;
# * two that are **apart**, or at an angle, leave empty space in BB_ij: V^ratio < 1.
#
# `merge.pair_ratios` scores a batch of pairs at once; BB_ij comes from `geometry.cuboids_bounding_box`.

# %%
def box_set(centres, halves, quats=None):
    M = len(centres)
    q = np.tile([1.0, 0, 0, 0], (M, 1)) if quats is None else np.asarray(quats, float)
    return CuboidSet(q, np.asarray(centres, float), np.asarray(halves, float), np.ones(M), np.arange(M))


def ratio_of(cs, eps):
    r, t, s = (torch.as_tensor(a, dtype=torch.float64) for a in (cs.rotation, cs.translation, cs.half_size))
    return float(pair_ratios(r, t, s, torch.tensor([[0, 1]]), eps)[0])


def about_y(deg):
    a = np.radians(deg) / 2
    return [np.cos(a), 0.0, np.sin(a), 0.0]


pairs = {
    "touching": box_set([[-0.1, 0, 0], [0.1, 0, 0]], [[0.1, 0.05, 0.05]] * 2),
    "overlapping": box_set([[-0.06, 0, 0], [0.06, 0, 0]], [[0.1, 0.05, 0.05]] * 2),
    "apart": box_set([[-0.2, 0, 0], [0.2, 0, 0]], [[0.1, 0.05, 0.05]] * 2),
    "45 deg twist (a 'cylinder')": box_set([[0, 0, 0], [0, 0, 0]], [[0.07, 0.2, 0.07]] * 2, [about_y(0), about_y(45)]),
}
for name, cs in pairs.items():
    print(f"{name:26s} V_ratio = {ratio_of(cs, 0.0):.3f}   with ε_size = 0.01: {ratio_of(cs, 0.01):.3f}")

# %% [markdown]
# Touching boxes sit *exactly* at 1, so a strict test V^ratio > θ_merge = 1.0 would never merge them, and real
# predictions are never exactly aligned anyway. The paper therefore scores the ratio on cuboids whose sizes are
# enlarged by a small ε_size: two touching enlarged boxes overlap by 2ε, which lifts the ratio just above 1.
# (fine2coarse adds ε_size = 0.01, about 1 % of the unit diagonal, to every half size; the merged box itself is the
# bounding box of the cuboids *as predicted*.) The twisted pair scores 1 too: two square sections of side 2a have
# area 8a², and so has their bounding square of side 2a√2. ε_size cannot lift it (both grow alike), so such a pair
# sits right at θ_merge = 1.0 (the paper's value for tables and humans) and small differences in size decide.

# %%
def y_up(pl):
    """Look at the current subplot from the front-right-top with +y up (the data's up axis)."""
    pl.camera_position = [(1.3, 1.0, 1.8), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0)]
    pl.reset_camera()


pl = pv.Plotter(shape=(1, 4), window_size=(1200, 300), off_screen=pv.OFF_SCREEN)
for k, (name, cs) in enumerate(pairs.items()):
    pl.subplot(0, k)
    viz.cuboid_plotter(cs, plotter=pl, opacity=0.6, title=f"{name}\nV_ratio {ratio_of(cs, 0.01):.2f}")
    y_up(pl)
pl.show()

# %% [markdown]
# ## Greedy merging and the ancestor masks
#
# Consider only cuboids with γ > 0.5. Score every pair, take the pair with the **largest** ratio, and if it is above
# θ_merge replace C_i by BB_ij (γ_i = 1) and drop C_j (γ_j = 0). Repeat, with the new C_i taking part, until no
# pair is above θ_merge. Each final cuboid keeps a bit mask: bit m is set when predicted cuboid m went into it.
#
# Three boxes in a row, predicted from latents 3, 5 and 9:

# %%
row = CuboidSet(np.tile([1.0, 0, 0, 0], (3, 1)), [[-0.2, 0, 0], [0, 0, 0], [0.2, 0, 0]], [[0.1, 0.05, 0.05]] * 3,
                np.ones(3), [3, 5, 9])
trace = merge_trace(row, stop_below=1.0, eps_size=cfg.eps_size)
for step in trace.steps:
    print(f"merge position {step.drop} into {step.keep} at V_ratio = {step.ratio:.4f}")
merged = trace.at(1.0)
print("final cuboids:", len(merged), " ancestors:", [bin(a) for a in merged.ancestors],
      " = latents", [[m for m in range(16) if a >> m & 1] for a in merged.ancestors])
assert merged.ancestors == [(1 << 3) | (1 << 5) | (1 << 9)]

# %% [markdown]
# The first merge scores 2(0.1 + ε)/(0.2 + ε) ≈ 1.048, the second only (0.3 + 2ε)/(0.3 + ε) ≈ 1.032: the longer the
# merged box, the less the enlargement helps. So θ_merge = 1.04 would stop after the first merge.
#
# The pair chosen in each round does not depend on θ_merge; θ_merge only decides when to stop. So a `MergeTrace`
# recorded once down to the lowest threshold gives the result for every θ_merge (`trace.at(θ)`), which makes the
# sweep below and the slider cheap.

# %%
print({theta: len(trace.at(theta)) for theta in (1.0, 1.035, 1.04, 1.05)})

# %% [markdown]
# ## A real prediction
#
# We load a trained checkpoint of the category and one of its test shapes. If the course's checkpoints are not
# there yet (`make checkpoints` trains them), we use a stand-in: an over-segmented table whose top is split into
# overlapping slabs and whose legs are split into touching halves, scored against the table itself.

# %%
def find_model(category):
    from fine2coarse.evaluate import find_checkpoints

    if not Path(CHECKPOINTS).is_dir():
        return None
    found = [c for c in find_checkpoints(CHECKPOINTS) if c["category"] == category and c["schedule"] != "constant"]
    return found[0]["path"] if found else None


def find_test_shapes(category):
    from fine2coarse.data.dataset import PreparedDataset

    for manifest in sorted(Path(DATA).rglob("manifest.csv")) if Path(DATA).is_dir() else []:
        ds = PreparedDataset(manifest.parent)
        recs = ds.records(split="test", category=category)
        if recs:
            return ds, recs
    return None, []


def stand_in():
    """An over-segmented table ('prediction') and the table itself (ground truth)."""
    top_t, top_s = [0.0, 0.12, 0.0], [0.32, 0.025, 0.2]
    legs = [[sx * 0.28, -0.08, sz * 0.17] for sx in (-1, 1) for sz in (-1, 1)]
    gt = box_set([top_t] + legs, [top_s] + [[0.025, 0.18, 0.025]] * 4)
    parts_t = [[-0.2, 0.12, 0.0], [0.0, 0.12, 0.0], [0.2, 0.12, 0.0]]
    parts_s = [[0.12, 0.025, 0.2]] * 3
    for x, y, z in legs:
        parts_t += [[x, y - 0.09, z], [x, y + 0.09, z]]
        parts_s += [[0.025, 0.09, 0.025]] * 2
    M = len(parts_t)
    pred = CuboidSet(np.tile([1.0, 0, 0, 0], (M, 1)), parts_t, parts_s, np.full(M, 0.9), np.arange(M))
    shape = {"surface_points": sample_cuboid_surfaces(gt, 8192, seed=1), "occupancy": grid.pack(grid_occupancy(gt)),
             "source": "stand-in table"}
    return pred, shape


ckpt_path = find_model(CATEGORY)
ds, records = find_test_shapes(CATEGORY)
if ckpt_path is not None and records:
    from fine2coarse.inference import fit_point_count, load_model, predict_cuboid_sets

    model, mcfg, meta = load_model(ckpt_path)
    eps, theta0 = mcfg.eps_size, mcfg.merge_threshold_for(CATEGORY)

    def predict_shape(rec):
        shape = ds.load(rec)
        pts = fit_point_count(shape["surface_points"], mcfg.num_points, seed=0)
        return predict_cuboid_sets(model, [pts], sources=[shape["source"]])[0], shape

    prediction, shape = predict_shape(records[0])
    print(f"checkpoint {ckpt_path} (epoch {meta['epoch']}), shape {shape['source']}")
else:
    print(f"no trained {CATEGORY} checkpoint and test data under {CHECKPOINTS} / {DATA}: using the stand-in table")
    eps, theta0 = cfg.eps_size, cfg.merge_threshold_for("table")
    prediction, shape = stand_in()
    records = []
print(f"{len(prediction)} active latents, {int((prediction.existence > 0.5).sum())} with γ > 0.5; θ_merge = {theta0}")

# %% [markdown]
# ## θ_merge, live
#
# Left: the predicted cuboids with γ > 0.5, each coloured like the merged cuboid it ends in (so cuboids of one
# colour are *ancestors* of one cuboid of Ĉ). Right: Ĉ. Below: Num, CD and IoU of Ĉ against the ground truth.
# Moving the slider replays the recorded merge sequence (`trace.at(θ)`); nothing is predicted again.

# %%
shape_trace = merge_trace(prediction, stop_below=0.8, eps_size=eps)


def merge_view(theta):
    merged = shape_trace.at(theta)
    groups = shape_trace.groups(theta)  # predicted cuboid -> its merged cuboid
    before = CuboidSet(shape_trace.initial.rotation, shape_trace.initial.translation, shape_trace.initial.half_size,
                       shape_trace.initial.existence, merged.index[groups])  # colour = the merged cuboid's index
    pl = pv.Plotter(shape=(1, 2), window_size=(900, 420), off_screen=True)
    pl.subplot(0, 0)
    viz.cuboid_plotter(before, plotter=pl, title=f"predicted: {len(before)} cuboids")
    y_up(pl)
    pl.subplot(0, 1)
    viz.cuboid_plotter(merged, plotter=pl, title=f"merged at theta_merge = {theta:.2f}: {len(merged)} cuboids")
    y_up(pl)
    pl.link_views()
    m = shape_metrics(merged, shape, seed=0)
    text = (f"<p>θ_merge = {theta:.2f}: <b>Num {m['num']}</b>, CD {m['cd']:.4f}, IoU {100 * m['iou']:.1f}%"
            f" &nbsp; (merges done: {len(before) - len(merged)})</p>")
    return pl, text


panel = viz.slider_panel(merge_view, theta=viz.float_slider("θ_merge", 0.8, 1.6, theta0, step=0.02),
                         title="Merging primitives")
panel

# %% [markdown]
# The slider is an ordinary widget value, so code can move it too (this is how the tests check the panel):

# %%
first = panel.pngs[0]
panel.set(theta=0.8)
low_num = len(shape_trace.at(0.8))
panel.set(theta=1.6)
assert len(shape_trace.at(1.6)) >= low_num
panel.set(theta=theta0)

# %% [markdown]
# ## The merge sweep (the paper's ablation)
#
# Average Num, CD and IoU over a few test shapes for θ_merge = 1.0 … 1.5 and without merging. In the paper
# (planes) Num rises from 5.33 to 6.54 and IoU from 48.9 % to 58.8 % as θ_merge goes from 1.0 to 1.5; without
# merging it is 7.00 cuboids and 61.1 %. Lower θ_merge: fewer cuboids, a coarser abstraction.

# %%
thetas = [1.0, 1.1, 1.2, 1.3, 1.4, 1.5]
cases = [predict_shape(r) for r in records[:SWEEP_SHAPES]] if records else [(prediction, shape)]
rows = {t: [] for t in thetas + ["w/o"]}
for pred_i, shape_i in cases:
    tr = merge_trace(pred_i, 1.0, eps)
    for t in thetas:
        rows[t].append(shape_metrics(tr.at(t), shape_i, seed=0))
    rows["w/o"].append(shape_metrics(tr.initial, shape_i, seed=0))
print(f"{'θ_merge':>8} {'Num':>6} {'CD':>7} {'IoU%':>6}   ({len(cases)} shapes)")
for t, ms in rows.items():
    print(f"{t!s:>8} {np.mean([m['num'] for m in ms]):6.2f} {np.mean([m['cd'] for m in ms]):7.4f}"
          f" {100 * np.mean([m['iou'] for m in ms]):6.1f}")

# %%
import matplotlib.pyplot as plt

fig, axes = plt.subplots(1, 3, figsize=(10, 3))
for ax, key, label in zip(axes, ("num", "cd", "iou"), ("Num", "CD", "IoU")):
    ax.plot(thetas, [np.mean([m[key] for m in rows[t]]) for t in thetas], "o-")
    ax.axhline(np.mean([m[key] for m in rows["w/o"]]), color="gray", ls="--", label="w/o merging")
    ax.set_xlabel("θ_merge")
    ax.set_title(label)
axes[0].legend()
fig.tight_layout()

# %% [markdown]
# ## Summary
#
# - V^ratio = (V(C_i) + V(C_j)) / V(BB_ij) is 1 for face-touching cuboids, above 1 for cuboids overlapping along
#   an axis and below 1 for cuboids apart or at an angle; ε_size lifts touching pairs above 1.
# - The greedy merge repeatedly replaces the best pair by its bounding box while V^ratio > θ_merge; the order of
#   merges does not depend on θ_merge, so one recorded trace serves every threshold.
# - Ancestor bit masks (Python ints, one bit per latent) record which predicted cuboids became one; they are what
#   co-segmentation uses to give merged cuboids consistent labels.
#
# ## Exercises
#
# 1. Set ε_size to 0 and to 0.03 for the "touching" pair and the three boxes in a row. At which θ_merge do they
#    merge? Why does ε_size matter more for thin cuboids than for fat ones?
# 2. For your prediction, find the smallest θ_merge at which Num equals κ_min of the category. How much IoU does
#    that cost compared with no merging?
# 3. Write a merge that only uses axis-aligned bounding boxes (BB_ij = the AABB of both cuboids). On which pairs
#    of the prediction does it give a different V^ratio, and why?
#
# Solutions: `notebooks/solutions/07_merging_solutions.py`.
