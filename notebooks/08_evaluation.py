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
# # 08 · Evaluation: the paper's table, honest baselines, best and worst shapes
#
# **What you will understand.** Exactly how Chamfer distance (CD), IoU on a 128³ grid and Num are computed (and why
# published CD numbers differ by factors of 2 or 10 between papers), how fine2coarse's abstraction compares with
# the baselines a user would try first (one bounding box; k-means boxes at the same budget; the same network
# trained without the fine-to-coarse schedule), and where the abstraction fails.
#
# **What it builds on.** 07 (merging: f2c is the merged abstraction Ĉ), 06 (a trained checkpoint), 03 (prepared
# datasets with ground-truth occupancy).
#
# **Paper.** Section *Structured Shape Reconstruction* (Table "reconstruction": Num, CD, IoU per category) and the
# merge ablation (Table "ablation_merge").
#
# **Runtime** (measured, 2 shared CPU cores, one torch thread): learner mode 18 s, fast mode (`F2C_FAST=1`) 17 s.

# %% tags=["parameters"]
import os

FAST = os.environ.get("F2C_FAST", "0") == "1"  # tests set F2C_FAST=1: a few shapes only
CATEGORY = "chair"                              # category of the checkpoint and the test shapes
DATA = None                                     # None: the bundled data_samples/shapes
CHECKPOINTS = None                              # None: the shipped data_samples/checkpoints
LIMIT = 4 if FAST else None                     # test shapes per category (None: all)

# %%
from fine2coarse import course  # every path through the package, whatever folder the kernel starts in

DATA = course.resolve(DATA, course.shapes_dir())
CHECKPOINTS = course.resolve(CHECKPOINTS, course.checkpoints_dir())

# %%
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pyvista as pv

from fine2coarse import grid, vis
from fine2coarse.baselines import single_box

# %% [markdown]
# ## The data and the checkpoints
#
# We look for a prepared test split of `CATEGORY` under `DATA` and its checkpoints under `CHECKPOINTS` (the
# fine-to-coarse one, and the `schedule=constant` one for the fixed-count baseline). By default both are the bundled
# samples and the shipped checkpoints; with your own folders, a missing test split or checkpoint is an error that
# names the folder (no stand-in numbers that would look like results).
# %%
from fine2coarse.data.dataset import PreparedDataset
from fine2coarse.evaluate import evaluate
from fine2coarse.metrics import (
    chamfer_distance,
    grid_occupancy,
    sample_cuboid_surfaces,
    sample_ground_truth,
    shape_metrics,
)
from fine2coarse.tables import check_against_kmeans, format_table

data, (ckpt, fixed_ckpt) = course.find_test_dataset(DATA, CATEGORY), course.find_models(CHECKPOINTS, CATEGORY)
if data is None:
    raise FileNotFoundError(f"{DATA}: no prepared dataset with a {CATEGORY} test split (fine2coarse prepare makes one)")
if ckpt is None:
    raise FileNotFoundError(f"{CHECKPOINTS}: no fine-to-coarse {CATEGORY} checkpoint (make checkpoints trains them)")
print("data:", data, "\ncheckpoint:", ckpt, "\nfixed-count checkpoint:", fixed_ckpt)

# %% [markdown]
# ## The three metrics, by hand
#
# The paper: *"Chamfer distance (CD) is used to measure the surface reconstruction quality. We uniformly sample 2048
# points on the ground-truth shape surface and the predicted cuboid surface. To measure how well the abstraction does
# approximate the spatial volume of the original shape we compute Intersection over Union (IoU) on a uniformly sampled
# grid with the size of 128³. Furthermore, we report the mean number of used cuboid primitives (Num)."*
#
# **Chamfer distance.** 2048 points a on the ground-truth surface (drawn from the dataset's surface samples) and
# 2048 points b on the kept cuboids' surfaces, spread over the cuboids in proportion to their areas
# (`metrics.sample_ground_truth`, `metrics.sample_cuboid_surfaces`). The paper does not write its CD formula; with
# d(x, Y) = min_y ‖x − y‖, fine2coarse reports (`metrics.chamfer_distance`)
#
# $$ CD = \tfrac12\Big(\tfrac{1}{|a|}\sum_a d(a, b) + \tfrac{1}{|b|}\sum_b d(b, a)\Big) $$
#
# on shapes of unit bounding-box diagonal: unsquared, the mean of both directions. Other papers square the
# distances or add the directions instead of averaging. Same points, four numbers:

# %%
ds = PreparedDataset(data)
records = ds.records(split="test", category=CATEGORY)
shape = ds.load(records[0])
box = single_box(shape)
a = sample_ground_truth(shape["surface_points"], 2048, seed=0)
b = sample_cuboid_surfaces(box, 2048, seed=0)
for squared in (False, True):
    for reduction in ("mean", "sum"):
        cd = chamfer_distance(a, b, squared=squared, reduction=reduction)
        print(f"squared={squared!s:5}  {reduction:4s}: {cd:.5f}")

# %% [markdown]
# The squared variant is about the square of the unsquared one (here roughly 10× smaller), the summed one twice
# the mean. The paper's values (0.025 to 0.04) only make sense unsquared; see the docstring of
# `fine2coarse.metrics` for the full argument.
#
# **IoU.** The 128³ cell centres g of the normalisation cube [−0.5, 0.5]³ (`fine2coarse.grid`). Ground truth: the
# dataset's `occupancy` O_gt, computed by `prepare` with a robust inside test. Prediction: the union of the kept
# cuboids, O_Ĉ(g) = [g inside some C ∈ Ĉ] (`metrics.grid_occupancy`):
#
# $$ IoU = \frac{|O_{gt} \cap O_{\hat C}|}{|O_{gt} \cup O_{\hat C}|}, \qquad
#    Num = \frac{1}{|S|} \sum_{shapes} |\hat C| $$
#
# with Num the mean number of kept cuboids over the test shapes S (`metrics.shape_metrics` returns all three for
# one shape). A slice through the middle of the shape:

# %%
gt = grid.unpack(shape["occupancy"]).reshape(128, 128, 128)
pred = grid_occupancy(box).reshape(128, 128, 128)
k = int(np.argmax(gt.sum((0, 1))))  # the z-slice with the most occupied cells
fig, ax = plt.subplots(1, 1, figsize=(4, 4))
ax.imshow(gt[:, :, k].T.astype(int) + 2 * pred[:, :, k].T.astype(int), origin="lower", cmap="viridis")
ax.set_title(f"slice z = {k}: shape only (1), box only (2), both (3)")
print(f"IoU of the single box: {100 * (gt & pred).sum() / (gt | pred).sum():.1f}%;  Num = {len(box)}")

# %% [markdown]
# ## The table
#
# `fine2coarse.evaluate.evaluate` runs every method on every test shape with the same seeds (the command line
# `fine2coarse evaluate --checkpoint CKPT --data DATASET --split test --out metrics.json --baselines` does the same).
# Every network row comes from the one inference pipeline of notebook 07 (`abstraction.abstract_batch`: γ > 0.5,
# surplus cuboids discarded, merged). f2c is merged at the category's θ_merge, f2c_unmerged the same cuboids before
# merging, f2c_with_surplus the merged abstraction with the surplus cuboids kept (the paper's Num; `--keep-surplus`),
# kmeans_obb uses κ_min clusters, fixed_count is the network trained with a constant Γ = κ_min.

# %%
table, rows = evaluate([ckpt], data, split="test", with_baselines=True,
                       fixed_count=[fixed_ckpt] if fixed_ckpt else None, categories=[CATEGORY], limit=LIMIT,
                       progress=False)
print(format_table(table))
print("\n".join(check_against_kmeans(table)))

# %% [markdown]
# ## The paper's reconstruction table beside ours
#
# The paper's Table "reconstruction" (ShapeNet planes, chairs, tables; DFAUST humans; test sets of thousands of
# shapes; 1000 epochs on a GPU):
#
# | | method | plane | chair | table | human |
# |---|---|---|---|---|---|
# | **Num↓** | HCA | 7.14 | 6.38 | 4.44 | – |
# | | CAS | 10.64 | 9.77 | 7.64 | 7.50 |
# | | DPF_PPM | 15.93 | 11.42 | 9.45 | 16.00 |
# | | Ours | 6.03 | 8.37 | 5.67 | 6.02 |
# | **CD↓** | HCA | 0.040 | 0.054 | 0.058 | – |
# | | CAS | 0.029 | 0.036 | 0.044 | 0.029 |
# | | DPF_PPM | 0.035 | 0.056 | 0.056 | 0.040 |
# | | Ours | 0.026 | 0.036 | 0.035 | 0.032 |
# | **IoU%↑** | HCA | 36.2 | 39.3 | 29.7 | – |
# | | CAS | 38.1 | 49.5 | 37.1 | 32.0 |
# | | DPF_PPM | 55.4 | 44.3 | 42.3 | 44.4 |
# | | Ours | 56.0 | 54.9 | 45.1 | 58.8 |
#
# fine2coarse's merged abstraction (f2c) with the shipped cpu-preset checkpoints on the bundled procedural test shapes,
# computed now, beside the paper's "Ours" row. **These are not the same experiment**: other shapes (8 procedural test
# shapes per category instead of ShapeNet / DFAUST test sets), a network a fraction of the size pre-trained on the
# procedural variety corpus (from fine to coarse, then held at κ_min; notebook 06), and κ_min = 8 for chairs instead
# of 10. The comparison shows the scale, not a ranking.

# %%
from IPython.display import HTML, display

PAPER_OURS = {"airplane": (6.03, 0.026, 56.0), "chair": (8.37, 0.036, 54.9), "table": (5.67, 0.035, 45.1),
              "human": (6.02, 0.032, 58.8)}
all_cats = list(PAPER_OURS)
ours, _ = evaluate([course.checkpoint(c) for c in all_cats], data, split="test", with_baselines=False,
                   categories=all_cats, limit=LIMIT, progress=False)
cells = ""
for metric, k, fmt in (("Num↓", 0, "{:.2f}"), ("CD↓", 1, "{:.3f}"), ("IoU%↑", 2, "{:.1f}")):
    key = ("num", "cd", "iou")[k]
    mine = [ours[c]["f2c"][key] * (100 if key == "iou" else 1) for c in all_cats]
    cells += (f"<tr><td rowspan=2><b>{metric}</b></td><td>paper, Ours</td>"
              + "".join(f"<td>{fmt.format(PAPER_OURS[c][k])}</td>" for c in all_cats) + "</tr>"
              + "<tr><td>fine2coarse f2c (cpu preset)</td>" + "".join(f"<td>{fmt.format(v)}</td>" for v in mine) + "</tr>")
cells += ("<tr><td><b>Num↓</b></td><td>fine2coarse f2c_with_surplus (the paper's count)</td>"
          + "".join(f"<td>{ours[c]['f2c_with_surplus']['num']:.2f}</td>" for c in all_cats) + "</tr>")
display(HTML("<table><tr><th></th><th>method</th>" + "".join(f"<th>{c}</th>" for c in all_cats) + "</tr>" + cells
             + "</table>"))
assert all(ours[c]["f2c"]["num"] >= 1 for c in all_cats)
assert all(ours[c]["f2c_with_surplus"]["num"] >= ours[c]["f2c"]["num"] for c in all_cats)

# %% [markdown]
# **What the shipped network does.** Read the rows with the caveats above: our CD is the formula above (unsquared,
# the mean of both directions, on unit-diagonal shapes), our Num counts the cuboids after merging and without the
# surplus specks (the last row counts them, as the paper does), and our shapes are procedural. On them the shipped
# network's CD is below the paper's and its IoU above it in every category. Against the fixed-count network,
# pre-trained the same way, fine to coarse scores the higher IoU in most categories and its cuboids keep their
# meaning better from shape to shape (co-segmentation, notebook 09): `docs/results.md#bundled-procedural-test-shapes`
# has the table for every category, and `docs/results.md#real-meshes-every-shape-seeds-and-folds` the same comparison
# on real meshes, trained from scratch over seeds and fine-tuned over folds.

# %% [markdown]
# The claim to check: **f2c beats kmeans_obb on IoU and CD with the same or fewer cuboids.** If it did not, that
# would point at a bug (in training, merging or the metrics), not at a number to report quietly.
#
# ## The methods side by side
#
# One test shape, each method's cuboids over the ground-truth points.

# %%
from fine2coarse.abstraction import abstract_points
from fine2coarse.evaluate import LoadedCheckpoint
from fine2coarse.metrics import shape_seed

model = LoadedCheckpoint(ckpt)
fixed_model = LoadedCheckpoint(fixed_ckpt) if fixed_ckpt else None


def methods_of(shape):
    """{method: CuboidSet} of one prepared shape; the networks' through abstraction.abstract_points."""
    return course.methods_of(shape, model, CATEGORY, fixed_model)


def side_by_side(shape, title=""):
    """One column per method: its cuboids over the shape's points, with Num, CD and IoU."""
    return vis.methods_plotter(methods_of(shape), shape, title)


side_by_side(shape, shape["source"]).show()

# %% [markdown]
# **Browse the test shapes.** Pick any test shape of the category: each method's cuboids and its numbers, all in
# one PyVista view (`vis.live_scene`; the columns' cameras are linked). With `make lab` (PyVista's trame backend) the
# view is live: turn it with the mouse and every method turns with it, and picking another shape replaces the
# cuboids inside the view you turned. Under the static backend (the headless tests) each pick shows a new PNG.

# %%
sources = [str(rec["source"]) for rec in records]
columns = len(methods_of(shape))  # one subplot per method


def shape_view(pl, source):
    """Draw every method's cuboids of the test shape `source` into `pl`, one column each."""
    shape_i = ds.load(records[sources.index(source)])
    vis.methods_plotter(methods_of(shape_i), shape_i, source, plotter=pl)
    pl.link_views()


def shape_browser(live=None):
    return vis.live_scene(shape_view, source=vis.dropdown("test shape", sources), shape=(1, columns),
                          window_size=(260 * columns, 280), title=f"{CATEGORY}: the methods per shape", live=live)


shape_scene = shape_browser()
shape_scene

# %%
probe = shape_browser(live=False)  # always PNGs: a check, not a second live view
first = probe.pngs[0]
probe.set(source=sources[-1])
assert probe.pngs[0] != first, "another shape, another picture"

# %% [markdown]
# ## Best and worst shapes
#
# The per-shape rows say where the abstraction works and where it does not. Sorted by the IoU of f2c:

# %%
scored = sorted(rows, key=lambda r: r["methods"]["f2c"]["iou"])
for r in scored:
    f, km = r["methods"]["f2c"], r["methods"]["kmeans_obb"]
    print(f"{Path(r['source']).name:28s} f2c IoU {100 * f['iou']:5.1f}%  CD {f['cd']:.4f}  Num {f['num']}   "
          f"kmeans IoU {100 * km['iou']:5.1f}%")
by_source = {str(ds.load(rec)["source"]): rec for rec in records}
worst, best = scored[0], scored[-1]

# %%
side_by_side(ds.load(by_source[best["source"]]), "best: " + Path(best["source"]).name).show()

# %%
side_by_side(ds.load(by_source[worst["source"]]), "worst: " + Path(worst["source"]).name).show()

# %% [markdown]
# ## Beyond the paper: test-time refinement
#
# The network predicts cuboids for a whole collection at once, so on any one shape they fit loosely. fine2coarse can
# refine them (`--refine [STEPS]` on every command, `refine_steps=` in `abstraction.abstract_points`; `refine.py`):
# starting from the kept cuboids, each shape's rotations, translations and sizes are optimised on its own surface and
# volume points with the training's reconstruction losses, λ_surf L_surf + λ_vol L_vol (Eqs. 1–4 of notebook 04, γ
# held at 1), 200 Adam steps by default. The network is not changed. Gradient steps cannot carry a cuboid from the
# air onto a missing leg, so after them come the *structure moves* (`refine.refine_with_moves`): a cuboid that covers
# almost nothing on its own (floating, a speck, inside another) is re-seated on the largest patch of surface no
# cuboid covers, a cuboid is added for such a patch while fewer than 2 κ_min stand, the rest of the spare ones go, and
# the shapes that changed get another 100 steps. Every cuboid the network predicted keeps its global index and
# ancestor mask; a re-seated or added one takes a fresh index from κ_max on. The refined cuboids are merged at
# θ_merge as usual. The best and the worst test shape of the table, f2c against f2c_refined (about 1–4 s per shape
# on one thread):

# %%
for name, r in (("best", best), ("worst", worst)):
    shape_r = ds.load(by_source[r["source"]])
    plain = abstract_points(model.model, model.cfg, shape_r["surface_points"], category=CATEGORY, source=shape_r["source"])
    refined = abstract_points(model.model, model.cfg, shape_r["surface_points"], category=CATEGORY,
                              source=shape_r["source"], refine_steps=200, volume_points=shape_r["volume_points"])
    seed_r = shape_seed(0, shape_r["source"])  # the table's seed, so f2c matches its row
    m0, m1 = shape_metrics(plain.merged, shape_r, seed=seed_r), shape_metrics(refined.merged, shape_r, seed=seed_r)
    print(f"{name:5s} {Path(r['source']).name}: f2c Num {m0['num']} CD {m0['cd']:.4f} IoU {100 * m0['iou']:.1f}%  →  "
          f"f2c_refined Num {m1['num']} CD {m1['cd']:.4f} IoU {100 * m1['iou']:.1f}%   "
          f"(loss {refined.refine['loss_before']:.4f} → {refined.refine['loss_after']:.4f})")
    network_kept = [int(i) for i in refined.kept.index if i < model.cfg.kappa_max]  # not placed by a move
    assert set(network_kept) <= set(plain.kept.index.tolist()), "the network's cuboids keep their index"
    assert np.allclose(refined.predicted.half_size, plain.kept.half_size), "refinement starts from the kept cuboids"
    assert refined.refine["loss_after"] < refined.refine["loss_before"]
    print("      structure moves:", refined.refine["moves"])

pl = pv.Plotter(shape=(1, 2), window_size=(560, 280), off_screen=True)
for k, (title, cs) in enumerate((("f2c", plain.merged), ("f2c_refined", refined.merged))):
    pl.subplot(0, k)
    vis.cuboid_plotter(cs, points=shape_r["surface_points"][::4], plotter=pl, opacity=0.55, point_size=2, title=title)
pl.link_views()
pl.show()

# %% [markdown]
# The same colours on both sides for the network's cuboids: refinement moved and resized them and each kept its
# index (the checks above); a cuboid a move placed has a colour of its own. On all bundled test shapes it raises IoU
# from 71.3 / 65.4 / 67.0 / 65.7 % to 73.4 / 86.1 / 68.6 / 84.7 % (airplane / chair / human / table; `fine2coarse
# evaluate --checkpoint data_samples/checkpoints --data data_samples/shapes --split test --baselines --refine 200`,
# rows `f2c_refined` and `f2c_refined_unmerged`; `docs/results/bundled.json`): much on the chairs and tables, little
# on the planes and humans, whose cuboids already fit closely. The network's cuboids keep their index, so
# co-segmentation works on refined abstractions too (`fine2coarse cosegment ... --refine 200`). It is not in the
# paper, and it costs an optimisation per shape that the paper's single forward pass does not.

# %% [markdown]
# ## Beyond the paper: what IoU and CD miss
#
# A table top with one leg and a stick floating beside it can score a good IoU: a leg is a few percent of the
# volume and of the surface. Three numbers see structure (`fine2coarse.metrics`, thresholds in units of the unit
# diagonal, each with its reason beside the code), in every row of `evaluate`'s table and in `abstract`'s JSON:
#
# - **F-score at τ = 0.02** (Tatarchenko et al. 2019): precision P = share of points sampled on the cuboids'
#   surfaces within τ of the shape's surface, recall R = share of the shape's surface points within τ of the
#   cuboids' surfaces, F = 2PR / (P + R). A floating cuboid lowers P, a missing part lowers R.
# - **Stray cuboids**: a cuboid whose surface samples lie at a median distance of more than 0.05 from the shape.
#   The table reports the share of shapes with any (`Stray%`).
# - **Uncovered surface**: the share of the shape's surface points farther than 0.03 from every solid cuboid
#   (`Uncov%`): a leg, an arm, a wheel no cuboid covers.
#
# The worst shape of the table, before and after refinement with its structure moves:

# %%
from fine2coarse.metrics import structure_metrics

for title, cs in (("f2c", plain.merged), ("f2c_refined", refined.merged)):
    m = structure_metrics(cs, shape_r["surface_points"], seed=seed_r)
    print(f"{title:12s} F {m['fscore']:.3f} (P {m['precision']:.3f}, R {m['recall']:.3f})  stray {m['stray']}  "
          f"uncovered {100 * m['uncovered']:.1f}%")
    assert 0 <= m["fscore"] <= 1 and 0 <= m["uncovered"] <= 1

# %% [markdown]
# ## Departures from the paper
#
# The readings of this lesson's code where the paper is vague (`fine2coarse/metrics.py` and its DECISION notes):
#
# - **The CD formula**: "the paper does not define its CD". fine2coarse reports the unsquared distance, the mean of
#   the two directions (½ (a→b + b→a)), on shapes of unit diagonal; `squared=True` and `reduction="sum"` give the
#   other conventions. (Notebook 09's symmetry Δ is the squared, summed variant.)
# - **The frame**: every metric works in the normalised frame (unit bounding-box diagonal, centred), on the kept
#   cuboids (γ > 0.5, after merging when asked), seeded.
# - **Edge cases**: "an empty prediction of an empty shape is a perfect reconstruction"; "a half size of exactly 0
#   is allowed here: the k-means baseline's box of a cluster of one or of collinear points is flat".
# - **Beyond the paper, structure metrics**: "tau = 2 % of the diagonal, the F-score distance of Tatarchenko et al.
#   (CVPR 2019)"; "a cuboid is stray when the median distance of its surface to the shape exceeds 5 % of the
#   diagonal"; "a surface point is uncovered when it is farther than 3 % of the diagonal from every solid cuboid".
# - **Beyond the paper, surplus cuboids and refinement**: cuboids nearest to fewer than 1 % of the surface points go
#   before merging (notebook 07); test-time refinement is the project's addition (section above).

# %% [markdown]
# ## Summary
#
# - CD: 2048 ↔ 2048 points, unsquared, mean of both directions, on shapes of unit diagonal; the squared and summed
#   variants are one switch away (`squared=True`, `reduction="sum"`) for comparisons with other papers.
# - IoU: the union of the cuboids against the prepared occupancy at the 128³ cell centres; Num: the kept cuboids.
# - Every number is seeded per shape (`metrics.shape_seed`), so reruns and subsets give the same values, and
#   `fine2coarse evaluate` resumes from its per-shape file.
# - The baselines run through the same code: one box, k-means boxes at κ_min, and the fixed-count network; every
#   network row through the one pipeline (`abstraction.abstract_batch`), surplus cuboids discarded (f2c_with_surplus
#   keeps them: the paper's Num).
# - Test-time refinement (beyond the paper) fits each shape's kept cuboids to its points, then re-seats, adds and
#   removes cuboids where the surface is uncovered or a cuboid covers nothing of its own; the network's cuboids keep
#   their indices and ancestors.
# - F-score, stray cuboids and uncovered surface see what IoU and CD hide: floating cuboids and missing parts.
#
# ## Exercises
#
# Graded ★ (a few lines) to ★★★ (a small study).
#
# 1. ★ Report the table's f2c CD in the squared-and-summed convention (Paschalidou et al.) for the same shapes.
#    By which factor does it differ from fine2coarse's default?
# 2. ★ k-means clusters surface *and* volume points. Run kmeans_obb on surface points only for the worst shape; how do
#    IoU and CD change, and why?
# 3. ★★ How stable is the table? Evaluate with seeds 0, 1, 2 and report the spread of CD and IoU. How many test shapes
#    would you need for a difference of 0.001 in CD to mean something?
# 4. ★★★ **The paper's limitations.** *"Similar to previous work we assume our dataset to be axis-aligned. This allows
#    the network to learn the position and shape of common parts, but does not ensure that the network is aware of
#    the relationships between them. Introducing rotational-invariance to the prediction of primitives would enable
#    the network to be more approachable in real-world scenarios."* Turn the test shapes about their up axis by 0°,
#    15°, 30°, 45° and 90°, predict with the shipped checkpoint, turn the cuboids back, and report Num, CD and IoU.
#    Which part of the abstraction breaks first? The section also names merging as post-processing and the 2^n
#    ancestor codes: why would a learned merge (a loss) remove the need for them?
#
# Solutions: `notebooks/solutions/08_evaluation_solutions.py`.
