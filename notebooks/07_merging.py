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
# A θ_merge slider re-merges a real prediction inside one 3D view (turn it with the mouse under `make lab`) while
# Num, CD and IoU update.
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
#
# **Runtime** (measured, 2 shared CPU cores, one torch thread): learner mode 10 s, fast mode (`F2C_FAST=1`) 10 s.

# %% tags=["parameters"]
import os

FAST = os.environ.get("F2C_FAST", "0") == "1"  # tests set F2C_FAST=1: fewer shapes in the sweep
CATEGORY = "airplane"                           # the shipped category with the highest pair ratio (three planes above 1)
DATA = None                                     # None: the bundled data_samples/shapes
SWEEP_SHAPES = 3 if FAST else 8                 # test shapes averaged in the θ_merge sweep (8 = the whole test split)

# %%

import numpy as np
import pyvista as pv
import torch
import trimesh

from fine2coarse import course, geometry, vis
from fine2coarse.abstraction import abstract_batch, abstract_points, coverage_shares, discard_surplus, keep_at_least_one
from fine2coarse.checkpoints import load_model
from fine2coarse.config import Config
from fine2coarse.data.dataset import PreparedDataset
from fine2coarse.inference import fit_point_count, predict_cuboid_sets
from fine2coarse.merge import largest_pair_ratio, merge_cuboids, merge_trace, set_pair_ratios
from fine2coarse.metrics import shape_metrics, shape_seed

DATA = course.resolve(DATA, course.shapes_dir())
cfg = Config()
print(f"paper defaults: θ_merge per category {cfg.merge_threshold}, ε_size = {cfg.eps_size}")

# %% [markdown]
# ## The volume ratio
#
# The paper: *"Cuboids that overlap completely or in part can be detected by computing the ratio V^ratio of the sum
# of their volumes and the volume of their bounding box. [...] we first compute the oriented bounding box BB_ij for
# every existing cuboid pair C_i, C_j. Next, we compute the volume ratio"*
#
# $$ V^{ratio}_{ij} = \frac{V(C_i) + V(C_j)}{V(BB_{ij})} $$
#
# *"and select the pair with the largest ratio. If the ratio is above a threshold V^ratio_ij > θ_merge, we
# substitute the parameters of C_i with the parameters of BB_ij and set the existence probability γ̂_i = 1,
# γ̂_j = 0."* And on ε_size: *"To counteract inaccurate alignment of thin cuboids, we estimate the volume ratio
# V^ratio using cuboids with an increased size by a small fraction ε_size"*:
#
# $$ V^{ratio}_{ij}(\varepsilon) = \frac{V(C_i^{+\varepsilon}) + V(C_j^{+\varepsilon})}{V(BB(C_i^{+\varepsilon}, C_j^{+\varepsilon}))},
#    \qquad C^{+\varepsilon}:\ s \mapsto s + \varepsilon_{size} $$
#
# → `merge.pair_ratios(r, t, s, pairs, eps_size)` (a batch of pairs), `merge.merge_trace` / `merge.merge_cuboids`
# (the greedy loop). fine2coarse's reading of "a small fraction": ε_size = 0.01 is *added* to every half size
# (about 1 % of the unit diagonal), and the merged box is the bounding box of the cuboids *as predicted*, not of the
# enlarged ones, so merging never grows the abstraction by ε_size.
#
# * two cuboids that **touch along a face** fill their bounding box exactly: V^ratio = 1;
# * two that **overlap along an axis** count the overlap twice: V^ratio > 1;
# * two that are **apart** leave empty space in BB_ij: V^ratio < 1.

# %%
def ratio_of(cs, eps):
    """V^ratio of the pair (0, 1) of `cs` (merge.pair_ratios, cuboids enlarged by eps)."""
    return float(set_pair_ratios(cs, eps, [[0, 1]])[0])


pairs = {
    "touching": vis.box_set([[-0.1, 0, 0], [0.1, 0, 0]], [[0.1, 0.05, 0.05]] * 2),
    "overlapping": vis.box_set([[-0.06, 0, 0], [0.06, 0, 0]], [[0.1, 0.05, 0.05]] * 2),
    "apart": vis.box_set([[-0.2, 0, 0], [0.2, 0, 0]], [[0.1, 0.05, 0.05]] * 2),
}
for name, cs in pairs.items():
    print(f"{name:12s} V_ratio = {ratio_of(cs, 0.0):.3f}   with ε_size = 0.01: {ratio_of(cs, 0.01):.3f}")
assert np.isclose(ratio_of(pairs["touching"], 0.0), 1.0)

# %% [markdown]
# Touching boxes sit *exactly* at 1, so a strict test V^ratio > θ_merge = 1.0 would never merge them, and real
# predictions are never exactly aligned anyway. Scored on cuboids enlarged by ε_size, two touching boxes overlap by
# 2ε, which lifts the ratio just above 1.
#
# ## The case merging exists for: two cuboids twisted by 45°
#
# *"Especially, when two cuboids try to approximate the shape of a cylinder they tend to overlap and rotate by 45°
# along the rotation symmetry axis, e.g. the corpus of an airplane or a round tabletop of a table."* Take two equal
# boxes with a square section of side 2a, one turned by 45° about their common long axis (y). Together they form an
# eight-pointed star whose convex hull is a regular octagon. Its **minimal** bounding box is the square aligned with
# the octagon's edges, of side 2a√2·cos(π/8), so
#
# $$ V^{ratio} = \frac{2 \cdot 4a^2}{8 a^2 \cos^2(\pi/8)} = \frac{1}{\cos^2(\pi/8)} \approx 1.172 > 1, $$
#
# an overlap the merge should catch. A box in the frame of either cuboid (side 2a√2) gives exactly 1: it hides
# the overlap. fine2coarse scores pairs with the minimal box: `geometry.minimal_bounding_box(points)` tries every box
# with a face flush with a face of the points' convex hull (the method of `trimesh.bounds.oriented_bounds`,
# vectorised), and `merge.pair_ratios` uses it on the 16 corners (`geometry.cuboids_minimal_box`). We read the ratio
# from the library, check the box against trimesh's, and contrast it with a box that only tries a few frames
# (`geometry.cuboids_bounding_box`: the best of the cuboids' own frames and the PCA frame of the corners).

# %%
a, h = 0.07, 0.2
twisted = vis.box_set([[0, 0, 0], [0, 0, 0]], [[a, h, a]] * 2, [vis.axis_angle([0, 1, 0], 0), vis.axis_angle([0, 1, 0], 45)])
r, t, s_ = twisted.tensors(torch.float64)
corners16 = geometry.corners(r, t, s_)[0].reshape(-1, 3).numpy()
pair_volume = 2 * 8 * a * a * h
library_ratio = ratio_of(twisted, 0.0)                                  # merge.pair_ratios: what merging uses
box_q, box_t, box_s = geometry.minimal_bounding_box(corners16)          # the box itself: rotation, centre, half size
_, extents = trimesh.bounds.oriented_bounds(corners16)                  # an independent minimal box
_, _, old_s = geometry.cuboids_bounding_box(r, t, s_)           # the candidate-frame box
old_ratio = float(pair_volume / geometry.volume(old_s)[0])
print(f"merge.pair_ratios (minimal box):        V_ratio = {library_ratio:.4f}   1/cos²(π/8) = {1 / np.cos(np.pi / 8) ** 2:.4f}")
print(f"geometry.minimal_bounding_box extents {np.sort(2 * box_s).round(4)}")
print(f"trimesh.bounds.oriented_bounds extents {np.sort(extents).round(4)}: V_ratio = {pair_volume / np.prod(extents):.4f}")
print(f"geometry.cuboids_bounding_box (own + PCA frames): V_ratio = {old_ratio:.4f}")
assert np.isclose(library_ratio, 1 / np.cos(np.pi / 8) ** 2, rtol=1e-6)
assert np.isclose(np.prod(2 * box_s), np.prod(extents), rtol=1e-6), "the library's box is trimesh's minimal box"
assert np.isclose(old_ratio, 1.0, atol=1e-6), "in either cuboid's frame the box hides the overlap"
pairs["45° twist, minimal box"] = twisted

# %% [markdown]
# The minimal box gives 1.17, the paper's overlapping case: the pair merges at every θ_merge below 1.17, so at the
# table and human θ_merge = 1.0 (not at the plane's 1.2 or the chair's 1.4). The box in one cuboid's frame (or the PCA frame of the
# corners, which for this symmetric star is not unique) gives 1.000: with it the pair would sit exactly at θ_merge =
# 1.0 and never merge. That is why BB_ij must be the minimal box, as the paper's "oriented bounding box" asks.

# %%
pl = pv.Plotter(shape=(1, 4), window_size=(1200, 300), off_screen=pv.OFF_SCREEN)
for k, (name, cs) in enumerate(pairs.items()):
    pl.subplot(0, k)
    ratio = library_ratio if cs is twisted else ratio_of(cs, 0.01)
    vis.cuboid_plotter(cs, plotter=pl, opacity=0.6, title=f"{name}\nV_ratio {ratio:.2f}")
    if cs is twisted:  # the library's minimal box as a wire frame
        frame = np.eye(4)
        frame[:3, :3] = geometry.quaternion_to_matrix(torch.as_tensor(box_q)).numpy()
        frame[:3, 3] = box_t
        box = trimesh.creation.box(extents=2 * box_s, transform=frame)
        pl.add_mesh(pv.wrap(box).extract_feature_edges(), color="black", line_width=2)
    vis.y_up(pl)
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
row = vis.box_set([[-0.2, 0, 0], [0, 0, 0], [0.2, 0, 0]], [[0.1, 0.05, 0.05]] * 3, index=[3, 5, 9])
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
# ## From a network to the cuboids that merging sees
#
# Merging works on what inference keeps. The steps, once by hand for the first chair test shape, and then the same
# through the package's one pipeline, `abstraction.abstract_points` (every command and the rest of this notebook
# call it, or `abstract_batch` for many shapes):
#
# 1. fit the point count: a seeded subset of `num_points` surface points (`inference.fit_point_count`);
# 2. predict every active latent's cuboid and γ (`inference.predict_cuboid_sets`);
# 3. keep the cuboids with γ > 0.5, at least one (`abstraction.keep_at_least_one`, then `.existing()`): the paper's C;
# 4. discard the surplus cuboids (`abstraction.discard_surplus`, below; not in the paper);
# 5. merge at θ_merge (`merge.merge_cuboids`): Ĉ.

# %%
prepared = PreparedDataset(DATA)
chair_model, chair_cfg, _ = load_model(course.checkpoint("chair"))
chair0 = prepared.load(prepared.records(split="test", category="chair")[0])
cloud = fit_point_count(chair0["surface_points"], chair_cfg.num_points, shape_seed(0, chair0["source"]))  # 1.
predicted = predict_cuboid_sets(chair_model, [cloud], sources=[chair0["source"]])[0]                     # 2.
existing = keep_at_least_one(predicted)[0].existing()                                                     # 3.
kept, surplus = discard_surplus(existing, cloud)                                                          # 4.
merged_by_hand = merge_cuboids(kept, chair_cfg.merge_threshold_for("chair"), chair_cfg.eps_size)          # 5.

ab = abstract_points(chair_model, chair_cfg, chair0["surface_points"], category="chair", source=chair0["source"])
assert list(ab.existing.index) == list(existing.index) and list(ab.kept.index) == list(kept.index)
assert list(ab.merged.index) == list(merged_by_hand.index) and np.allclose(ab.merged.half_size, merged_by_hand.half_size)
print(f"{chair0['source']}: {len(predicted)} active latents, {len(existing)} with γ > 0.5, {len(kept)} kept, "
      f"{len(merged_by_hand)} after merging (the pipeline gives the same cuboids)")

# %% [markdown]
# ## Surplus cuboids (a departure from the paper)
#
# L_abs keeps κ_min cuboids alive whatever the shape, and Eq. 1 weights a cuboid's surface loss by its area, so a
# cuboid for which the shape has no part shrinks to a speck somewhere and costs almost nothing (notebook 06). It has
# γ > 0.5, so the paper's Num counts it. fine2coarse discards, by default, every kept cuboid that is the nearest cuboid
# of fewer than 1 % of the surface points the network saw (`abstraction.SURPLUS_SHARE`, `coverage_shares`); the
# others keep their global index and ancestor mask. `--keep-surplus` on the command line (`keep_surplus=True` here)
# keeps them, and `fine2coarse evaluate` reports both counts (`f2c` and `f2c_with_surplus`). The chair above:

# %%
shares = coverage_shares(existing, cloud)
for index, share in zip(existing.index, shares):
    print(f"latent {int(index):2d}: nearest cuboid of {100 * share:5.1f} % of the points"
          + ("   → surplus" if int(index) in set(surplus.index.tolist()) else ""))
assert all(sh < 0.01 for sh, i in zip(shares, existing.index) if int(i) in set(surplus.index.tolist()))

# %% [markdown]
# Every shipped category through the pipeline, its test shapes with and without the surplus cuboids: the number of
# kept cuboids (Num before merging, then after merging at the category's θ_merge) and each shape's **largest pair
# ratio** (ε_size included; the ratio of the first greedy merge). A shape merges at all only when its largest ratio
# is above θ_merge (`merge.largest_pair_ratio`; `python scripts/merge_ratios.py` prints the same ratios).

# %%
largest, largest_with, cases_of, num = {}, {}, {}, {}
for category in ("chair", "table", "airplane", "human"):
    model, mcfg, _ = load_model(course.checkpoint(category))
    shapes = [prepared.load(r) for r in prepared.records(split="test", category=category)]
    abstractions = abstract_batch(model, mcfg, shapes, category=category)
    cases_of[category] = list(zip(abstractions, shapes))
    theta_c, eps_c = mcfg.merge_threshold_for(category), mcfg.eps_size
    largest[category] = [largest_pair_ratio(x.kept, eps_c) for x in abstractions]
    largest_with[category] = [largest_pair_ratio(x.existing, eps_c) for x in abstractions]
    num[category] = (np.mean([len(x.existing) for x in abstractions]), np.mean([len(x.kept) for x in abstractions]),
                     np.mean([len(merge_cuboids(x.existing, theta_c, eps_c)) for x in abstractions]),
                     np.mean([len(x.merged) for x in abstractions]))
    merging = sum(x > theta_c for x in largest[category])
    print(f"{category:8s} θ_merge {theta_c:.1f}: Num with surplus {num[category][0]:.2f} → {num[category][2]:.2f} merged, "
          f"surplus discarded {num[category][1]:.2f} → {num[category][3]:.2f} merged; {merging} of {len(shapes)} shapes merge")
    print(f"         largest ratio per shape {np.round(largest[category], 3)}"
          f"\n         with the surplus kept   {np.round(largest_with[category], 3)}")
assert max(largest[CATEGORY]) > 1, f"no {CATEGORY} shape has an overlapping pair (ratio above 1)"
assert all(sum(x > Config().merge_threshold_for(c) for x in xs) == sum(len(a.merged) < len(a.kept) for a, _ in cases_of[c])
           for c, xs in largest.items()), "a shape merges exactly when its largest pair ratio is above θ_merge"
assert max(largest["chair"]) < 1, "no chair pair even touches once the surplus is discarded"
assert max(largest_with["chair"]) < Config().merge_threshold_for("chair"), "no chair merges, even with the surplus"
assert all(n_with >= n_without for n_with, n_without, *_ in num.values()), "discarding never adds cuboids"

# %% [markdown]
# **What the shipped networks do** (the lines above; `docs/results.md#merging-at-θ_merge` lists every shape's
# ratio). Discarding the specks lowers Num where κ_min is more than a shape has parts (the tables lose the most, the
# planes and humans nothing) at the same CD and IoU, since a speck covers almost no surface and no volume. At the
# paper's thresholds almost nothing merges: the shipped cuboids tile the parts, one cuboid per part, instead of
# overlapping, so a chair's best pair leaves much of its box empty, far below the chairs' θ_merge. What does merge is
# a thin stick lying along one edge of a table top (it passes the tables' θ_merge and folds into the top); a few
# planes have a slightly overlapping pair, which would merge only below the planes' θ_merge. The paper's ShapeNet
# abstractions overlap more, which is why its merge table (below) keeps changing over the whole range of θ_merge.
#
# We look at the shape of `CATEGORY` whose largest ratio is highest.

# %%
cases = cases_of[CATEGORY]
theta0, eps = Config().merge_threshold_for(CATEGORY), Config().eps_size
best = int(np.nanargmax(largest[CATEGORY]))
best_ab, shape = cases[best]
prediction = best_ab.kept  # the cuboids merging starts from
print(f"{shape['source']}: {len(best_ab.active)} active latents, {len(best_ab.existing)} with γ > 0.5, "
      f"{len(prediction)} kept; largest pair ratio {largest[CATEGORY][best]:.3f}, θ_merge = {theta0}")

# %% [markdown]
# ## θ_merge, live
#
# Left: the predicted cuboids with γ > 0.5, each coloured like the merged cuboid it ends in (so cuboids of one
# colour are *ancestors* of one cuboid of Ĉ). Right: Ĉ. Below: Num, CD and IoU of Ĉ against the ground truth.
# Moving the slider replays the recorded merge sequence (`trace.at(θ)`); nothing is predicted again. For the plane
# above nothing merges at its θ_merge: move the slider below its largest pair ratio (printed above) to see its
# overlapping pair become one box.
#
# Both sides are one PyVista view (`vis.live_scene`): `merge_view` draws into it and every slider move replaces its
# cuboids. With `make lab` (PyVista's trame backend) the view is live: drag it with the mouse to turn both sides
# (their cameras are linked), and the slider re-merges inside the view you turned. Under the static backend (the
# headless tests) each move shows a new PNG of the same view.

# %%
shape_trace = merge_trace(prediction, stop_below=0.8, eps_size=eps)


def merge_view(pl, theta):
    """Draw the predicted cuboids (left) and Ĉ at `theta` (right) into the live plotter `pl`; the numbers as HTML."""
    merged = shape_trace.at(theta)
    groups = shape_trace.groups(theta)  # predicted cuboid -> its merged cuboid
    initial = shape_trace.initial
    before = type(initial)(initial.rotation, initial.translation, initial.half_size, initial.existence,
                           merged.index[groups])  # colour = the merged cuboid's index
    pl.subplot(0, 0)
    vis.cuboid_plotter(before, plotter=pl, title=f"predicted: {len(before)} cuboids")
    pl.subplot(0, 1)
    vis.cuboid_plotter(merged, plotter=pl, title=f"merged at theta_merge = {theta:.2f}: {len(merged)} cuboids")
    pl.link_views()
    m = shape_metrics(merged, shape, seed=0)
    return (f"<p>θ_merge = {theta:.2f}: <b>Num {m['num']}</b>, CD {m['cd']:.4f}, IoU {100 * m['iou']:.1f}%"
            f" &nbsp; (merges done: {len(before) - len(merged)})</p>")


merge_scene = vis.live_scene(merge_view, theta=vis.float_slider("θ_merge", 0.8, 1.6, theta0, step=0.02),
                             shape=(1, 2), window_size=(900, 420), title="Merging primitives")
merge_scene

# %% [markdown]
# The slider is an ordinary widget value, so code can move it too. The check moves a second, hidden scene that
# always draws PNGs (`live=False`; your slider above stays where you put it): the picture and the numbers follow
# θ_merge, and a lower θ_merge never leaves more cuboids than a higher one.

# %%
probe = vis.live_scene(merge_view, theta=vis.float_slider("θ_merge", 0.8, 1.6, theta0, step=0.02), shape=(1, 2),
                       window_size=(900, 420), live=False)
first, first_text = probe.pngs[0], probe.text
probe.set(theta=0.8)
if len(shape_trace.at(0.8)) < len(shape_trace.at(theta0)):
    assert probe.pngs[0] != first and probe.text != first_text, "fewer cuboids, another picture and other numbers"
assert len(shape_trace.at(1.6)) >= len(shape_trace.at(0.8))

# %% [markdown]
# ## The merge sweep (the paper's ablation)
#
# The paper: *"Using a smaller value for θ_merge leads to merging of more cuboids. Using less primitives results
# naturally in a less accurate reconstruction. Especially, when we merge only highly overlapping cuboids (large
# θ_merge) the reconstruction quality degrades only marginally."* Its table (planes and chairs, ShapeNet):
#
# | θ_merge | plane Num | plane CD | plane IoU % | chair Num | chair CD | chair IoU % |
# |---|---|---|---|---|---|---|
# | 1.0 | 5.33 | 0.031 | 48.9 | 7.03 | 0.040 | 52.3 |
# | 1.1 | 5.75 | 0.028 | 53.5 | 7.49 | 0.038 | 53.7 |
# | 1.2 | 6.03 | 0.026 | 56.0 | 7.79 | 0.038 | 54.5 |
# | 1.3 | 6.22 | 0.026 | 58.1 | 8.07 | 0.037 | 55.1 |
# | 1.4 | 6.35 | 0.025 | 58.6 | 8.37 | 0.036 | 54.9 |
# | 1.5 | 6.54 | 0.025 | 58.8 | 8.78 | 0.036 | 55.5 |
# | w/o | 7.00 | 0.024 | 61.1 | 10.00 | 0.035 | 58.8 |
#
# Here the same sweep over the test shapes of `CATEGORY` with its shipped checkpoint (CD and IoU as in notebook 08;
# our CD is not on the paper's scale, see there).

# %%
thetas = [1.0, 1.1, 1.2, 1.3, 1.4, 1.5]
rows = {t: [] for t in thetas + ["w/o"]}
for ab_i, shape_i in cases[:SWEEP_SHAPES]:
    tr = merge_trace(ab_i.kept, 1.0, eps)
    for t in thetas:
        rows[t].append(shape_metrics(tr.at(t), shape_i, seed=0))
    rows["w/o"].append(shape_metrics(tr.initial, shape_i, seed=0))
print(f"{'θ_merge':>8} {'Num':>6} {'CD':>7} {'IoU%':>6}   ({min(len(cases), SWEEP_SHAPES)} {CATEGORY} shapes)")
for t, ms in rows.items():
    print(f"{t!s:>8} {np.mean([m['num'] for m in ms]):6.2f} {np.mean([m['cd'] for m in ms]):7.4f}"
          f" {100 * np.mean([m['iou'] for m in ms]):6.1f}")
assert all(m["num"] == w["num"] for m, w in zip(rows[1.1], rows["w/o"])), "no pair is above 1.1"

# %% [markdown]
# Read the rows against the paper's: merging at the lowest θ_merge takes a few planes one cuboid lower at almost
# the same CD and IoU, and from 1.1 on nothing merges (the check above): the pairs that merge overlap little, so
# their bounding boxes are hardly larger than the two cuboids.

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
# ## Implement it
#
# Two functions to write; each checker cell runs yours and the package's (`fine2coarse.merge`) on random sets of
# turned boxes (`course.random_cuboid_set`, float64) and prints what differs. A stub that still raises
# `NotImplementedError` is skipped.
#
# **★★ V^ratio with a minimal box.** `my_pair_ratio(cub, i, j, eps_size)` for cuboids i and j of the CuboidSet
# `cub` (`cub.rotation` (M, 4) unit quaternions (w, x, y, z), `cub.translation` (M, 3), `cub.half_size` (M, 3)):
# enlarge both half sizes by ε_size, take their 16 corners (corner = t + R (±s_x, ±s_y, ±s_z),
# `geometry.quaternion_to_matrix` gives R), find BB_ij with `geometry.minimal_bounding_box(corners16,
# candidate_frames)` (pass the two rotation matrices (2, 3, 3) as candidates, as the package does) and return
# (V(C_i) + V(C_j)) / V(BB_ij) with V = 8 s_x s_y s_z.

# %%
def my_pair_ratio(cub, i, j, eps_size):
    raise NotImplementedError  # your code: a float


# %%
from fine2coarse.course import check_exercise, random_cuboid_set

rng = np.random.default_rng(7)
cases = [(random_cuboid_set(rng, 6), i, j, eps) for i, j in ((0, 1), (2, 5), (3, 4)) for eps in (0.0, 0.01)]
check_exercise(my_pair_ratio, lambda c, i, j, eps: float(set_pair_ratios(c, eps, [[i, j]])[0]), cases, atol=1e-7,
               name="my_pair_ratio")

# %% [markdown]
# **★★★ The greedy merge.** `my_merge_groups(cub, threshold, eps_size)`: merge greedily while the largest V^ratio
# (your `my_pair_ratio`) is above θ_merge = `threshold`. The larger of the two cuboids (by volume) is replaced by
# BB_ij of the two cuboids *as given* (not enlarged; the minimal box of their 16 corners, their frames as
# candidates) and takes part in later rounds; the other is dropped. Return which input cuboids ended up together:
# a sorted list of sorted lists of positions, e.g. `[[0, 2], [1]]`. The package's answer comes from the ancestor
# masks of `merge_trace(cub, threshold, eps_size)`.

# %%
def my_merge_groups(cub, threshold, eps_size):
    raise NotImplementedError  # your code: e.g. [[0, 2], [1]]


# %%
def package_groups(cub, threshold, eps_size):
    """The input positions that merge_trace puts into each final cuboid, as a sorted list of sorted lists."""
    ended_in = merge_trace(cub, threshold, eps_size).groups(threshold)  # (K,) final cuboid of every input
    return sorted(sorted(np.flatnonzero(ended_in == k).tolist()) for k in np.unique(ended_in))


cases = [(random_cuboid_set(rng, M), theta, 0.01) for M, theta in ((3, 0.5), (5, 0.6), (6, 0.7), (8, 0.8))]
check_exercise(my_merge_groups, package_groups, cases, name="my_merge_groups")

# %% [markdown]
# ## Departures from the paper
#
# The readings of this lesson's code where the paper is vague (the DECISION notes of `fine2coarse.merge`,
# `fine2coarse.config`, `fine2coarse.geometry` and `fine2coarse.abstraction`):
#
# - **ε_size**: "the paper calls eps_size 'a small fraction' without a value. We enlarge every half-size by this
#   absolute amount, on shapes normalised to unit bounding-box diagonal (about 1% of the diagonal)."
# - **The merged box**: "the ratio uses cuboids enlarged by ε_size (the paper), but the merged cuboid is the
#   bounding box of the cuboids as predicted, so merging never grows the abstraction by ε_size."
# - **Which cuboid plays C_i**: "the larger of the two (by volume; ties: the earlier one) plays C_i and keeps its
#   global index, so a merged cuboid carries the index of its dominant part."
# - **BB_ij** is the minimal-volume oriented box of the 16 corners (the paper says "oriented bounding box"); "a
#   tie within a relative 1e-9 goes to the earlier candidate (the given frames, then PCA), so boxes that share a
#   frame merge into a box in that frame."
# - **Surplus cuboids**: "a kept cuboid is surplus below the 1 % of the surface points that
#   diagnostics.summarize_prediction calls 'empty'"; they go before merging (`keep_surplus=True` keeps them).
# - **Degenerate cuboids**: "a half size of 0 is merged (MIN_HALF_SIZE above), a negative one or a zero quaternion
#   is refused."

# %% [markdown]
# ## Summary
#
# - V^ratio = (V(C_i) + V(C_j)) / V(BB_ij) is 1 for face-touching cuboids, above 1 for cuboids overlapping along
#   an axis and below 1 for cuboids apart; ε_size lifts touching pairs above 1. BB_ij must be the *minimal* box: two
#   cuboids twisted by 45° about a shared axis score 1/cos²(π/8) ≈ 1.17 with it (`geometry.minimal_bounding_box`,
#   what `merge.pair_ratios` uses), 1.000 with a box in one cuboid's frame.
# - Merging starts from what inference keeps (`abstraction.abstract_points`): γ > 0.5, and by default without the
#   surplus cuboids that cover < 1 % of the surface (a departure from the paper; the paper's Num counts them).
# - Whether a shape merges at all depends on its largest pair ratio against θ_merge. The shipped networks' cuboids
#   tile the parts, so at the paper's thresholds only a few tables (a thin stick along the top) merge.
# - The greedy merge repeatedly replaces the best pair by its bounding box while V^ratio > θ_merge; the order of
#   merges does not depend on θ_merge, so one recorded trace serves every threshold.
# - Ancestor bit masks (Python ints, one bit per latent) record which predicted cuboids became one; they are what
#   co-segmentation uses to give merged cuboids consistent labels.
#
# ## Exercises
#
# 1. Set ε_size to 0 and to 0.03 for the "touching" pair and the three boxes in a row. At which θ_merge do they
#    merge? Why does ε_size matter more for thin cuboids than for fat ones?
# 2. For the prediction above, walk Num(θ_merge) step by step: at which θ_merge does each merge happen, how much IoU
#    does each cost compared with no merging, and what is the smallest θ_merge with Num = κ_min?
# 3. Write a merge that only uses axis-aligned bounding boxes (BB_ij = the AABB of both cuboids). On which pairs
#    of the prediction does it give a different V^ratio, and why?
#
# Solutions: `notebooks/solutions/07_merging_solutions.py`.
