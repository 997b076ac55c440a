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
# # 08 · Evaluation: solutions
#
# Solutions to the exercises of `08_evaluation`. They need a prepared test split and a checkpoint: the course's
# samples (`data_samples/`, the shipped chair checkpoint and the 8 bundled test chairs), or, when those are missing,
# a small stand-in collection and checkpoint that the first cell makes in `outputs/08_evaluation`.
#
# **Runtime** (measured, one torch thread, `python notebooks/solutions/08_evaluation_solutions.py`): learner mode
# 7 s of CPU (19 s wall-clock on 2 cores shared with other work); fast mode (`F2C_FAST=1`) scores 3 shapes.

# %% tags=["parameters"]
import os

FAST = os.environ.get("F2C_FAST", "0") == "1"
CATEGORY = "chair"
DATA = None  # None: the bundled data_samples/shapes
CHECKPOINTS = None  # None: the shipped data_samples/checkpoints
STAND_IN = None  # None: outputs/08_evaluation beside data_samples/
LIMIT = 3 if FAST else 20

# %%
from fine2coarse import course  # every path through the package, whatever folder the kernel starts in

DATA = course.resolve(DATA, course.shapes_dir())
CHECKPOINTS = course.resolve(CHECKPOINTS, course.checkpoints_dir())
STAND_IN = course.output(STAND_IN, "08_evaluation")

# %%
import json
from pathlib import Path

import numpy as np

from fine2coarse.abstraction import abstract_points
from fine2coarse.baselines import kmeans_obb
from fine2coarse.checkpoints import find_checkpoint
from fine2coarse.data.dataset import PreparedDataset
from fine2coarse.evaluate import LoadedCheckpoint, evaluate
from fine2coarse.metrics import cuboid_chamfer, shape_metrics, shape_seed


def locate():
    """(dataset folder, checkpoint): the course's samples, else the stand-ins of 08_evaluation (made here if needed)."""
    from fine2coarse.cli import main as fine2coarse

    work = Path(STAND_IN)
    data = next((m.parent for m in (sorted(Path(DATA).rglob("manifest.csv")) if Path(DATA).is_dir() else [])
                 if PreparedDataset(m.parent).records(split="test", category=CATEGORY)), None)
    found = find_checkpoint(CHECKPOINTS, CATEGORY, missing_ok=True) if Path(CHECKPOINTS).is_dir() else None
    if data is None:
        data = work / "data"
        if not (data / "manifest.csv").is_file():
            fine2coarse(["generate", "--category", CATEGORY, "--count", "12", "--out", str(work / "meshes"), "--quiet"])
            fine2coarse(["prepare", str(work / "meshes"), "--out", str(data), "--quiet"])
    if found is not None:
        return data, found
    if not (work / "f2c" / "checkpoint.pt").is_file():
        fine2coarse(["train", "--config", "cpu", "--data", str(data), "--out", str(work / "f2c"), "--category",
                     CATEGORY, "--no-progress", "--set", "epochs=15", "kappa_max=16"])
    return data, work / "f2c" / "checkpoint.pt"


data, ckpt = locate()
ds = PreparedDataset(data)
records = ds.records(split="test", category=CATEGORY)[:LIMIT]
model = LoadedCheckpoint(ckpt)
theta = model.cfg.merge_threshold_for(CATEGORY)
print("data", data, "checkpoint", ckpt, "shapes", len(records))


def f2c_of(shape):
    """The f2c abstraction of a prepared shape (the table's: abstraction.abstract_points, merged at θ_merge)."""
    return abstract_points(model.model, model.cfg, shape["surface_points"], category=CATEGORY,
                           source=shape["source"]).merged


# %% [markdown]
# ## 1. The squared-and-summed convention
#
# Same seeds, same points, only the reduction changes. The ratio is not a constant: squaring weighs large
# distances more (E[d²] ≥ E[d]²), so the factor depends on the spread of the distances.

# %%
ratios = []
for rec in records:
    shape = ds.load(rec)
    cs = f2c_of(shape)
    s = shape_seed(0, shape["source"])
    ours = cuboid_chamfer(cs, shape["surface_points"], seed=s)
    theirs = cuboid_chamfer(cs, shape["surface_points"], seed=s, squared=True, reduction="sum")
    ratios.append(ours / theirs)
    print(f"{Path(shape['source']).name:24s} default {ours:.4f}   squared+summed {theirs:.5f}   ratio {ours / theirs:.1f}")
print(f"mean ratio default / squared-summed: {np.mean(ratios):.1f}")

# %% [markdown]
# ## 2. k-means on surface points only
#
# Without volume points the clusters follow the surface: a cluster can span two opposite sides of a thin part and
# its box then fills the gap, or wrap a patch of surface whose box is flat. We compare on the first shapes.

# %%
for rec in records[:3]:
    shape = ds.load(rec)
    k = model.cfg.kappa_min_for(CATEGORY)
    both = kmeans_obb(shape, k, seed=0)
    surface_only = kmeans_obb({k_: v for k_, v in shape.items() if k_ != "volume_points"}, k, seed=0)
    m_both, m_surf = shape_metrics(both, shape, seed=0), shape_metrics(surface_only, shape, seed=0)
    print(f"{Path(shape['source']).name:24s} surface+volume IoU {100 * m_both['iou']:5.1f}% CD {m_both['cd']:.4f}"
          f" | surface only IoU {100 * m_surf['iou']:5.1f}% CD {m_surf['cd']:.4f}")

# %% [markdown]
# ## 3. Seed stability
#
# The seed changes the input subset of the network, the CD samples and the k-means start. The spread over seeds,
# together with the spread over shapes (standard error = std / √n), tells how many shapes a CD difference needs.

# %%
seeds = (0, 1) if FAST else (0, 1, 2)
tables = [evaluate([ckpt], data, split="test", with_baselines=False, categories=[CATEGORY], limit=LIMIT, seed=s,
                   progress=False) for s in seeds]
cds = [t[0][CATEGORY]["f2c"]["cd"] for t in tables]
ious = [t[0][CATEGORY]["f2c"]["iou"] for t in tables]
per_shape = [r["methods"]["f2c"]["cd"] for r in tables[0][1]]
print(f"f2c CD over seeds {np.round(cds, 4)} (spread {np.ptp(cds):.4f}); IoU {np.round(ious, 3)}")
sd = float(np.std(per_shape, ddof=1)) if len(per_shape) > 1 else float("nan")
print(f"per-shape CD std {sd:.4f}: a difference of 0.001 is 2 standard errors with n ≈ {(2 * sd / 0.001) ** 2:.0f} shapes")

# %% [markdown]
# ## 4. The paper's limitations: axis-aligned data
#
# Turn the input points by an angle about y, predict, turn the predicted cuboids back (rotation R⁻¹·r, translation
# R⁻¹·t) and score them against the unturned shape, so CD and IoU use the shape's own ground truth. f2c without
# merging isolates what the network does: the pipeline's kept cuboids (γ > 0.5, surplus discarded;
# `merge_threshold=0`), and beside it the count with the surplus kept (γ > 0.5 only, the paper's Num).

# %%
import torch

from fine2coarse.cuboids import CuboidSet
from fine2coarse.geometry import matrix_to_quaternion, quaternion_to_matrix


def about_y(deg):
    a = np.radians(deg)
    return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])


angles = (0, 15, 30, 45, 90)
scores = {a: [] for a in angles}
with_surplus = {a: [] for a in angles}
for rec in records:
    shape = ds.load(rec)
    for a in angles:
        R = about_y(a)
        ab = abstract_points(model.model, model.cfg, (shape["surface_points"] @ R.T).astype(np.float32),
                             category=CATEGORY, source=shape["source"], merge_threshold=0)
        cs = ab.kept
        with_surplus[a].append(len(ab.existing))
        Rinv = torch.as_tensor(R.T)
        rot = quaternion_to_matrix(torch.as_tensor(cs.rotation, dtype=torch.float64))
        back = CuboidSet(matrix_to_quaternion(Rinv @ rot).numpy(), cs.translation @ R, cs.half_size, cs.existence,
                         cs.index)
        scores[a].append(shape_metrics(back, shape, seed=0))
print(f"{'angle':>6} {'Num':>6} {'CD':>7} {'IoU%':>6} {'Num with surplus':>17}   ({len(records)} {CATEGORY} test shapes, unmerged)")
for a in angles:
    print(f"{a:>5}° {np.mean([m['num'] for m in scores[a]]):6.2f} {np.mean([m['cd'] for m in scores[a]]):7.4f} "
          f"{100 * np.mean([m['iou'] for m in scores[a]]):6.1f} {np.mean(with_surplus[a]):17.2f}")
iou = {a: np.mean([m["iou"] for m in scores[a]]) for a in angles}
cd = {a: np.mean([m["cd"] for m in scores[a]]) for a in angles}
assert iou[90] < iou[0]
shipped = Path(data) == Path(course.shapes_dir())  # the bundled shapes and the shipped checkpoint, not a stand-in
if shipped:
    assert iou[45] < 0.5 * iou[0] and cd[45] > cd[0] and cd[90] > cd[0], "turned inputs lose half the IoU by 45°"
# unturned, on every bundled test chair, this is the evaluation table's f2c_unmerged (`make results`)
results = Path(course.__file__).resolve().parents[1] / "docs" / "results" / "bundled.json"
if results.is_file() and shipped and len(records) == len(ds.records(split="test", category=CATEGORY)):
    table = json.loads(results.read_text())["results"][CATEGORY]["f2c_unmerged"]
    assert np.isclose(iou[0], table["iou"]) and np.isclose(np.mean([m["num"] for m in scores[0]]), table["num"])
    print(f"0°: the table's f2c_unmerged (docs/results/bundled.json): IoU {100 * table['iou']:.1f}%, Num {table['num']:.2f}")

# %% [markdown]
# Expected output: the scores are best at 0° and fall fast with the angle: by 45° the IoU is less than half of
# the unturned one, and CD grows (the cell asserts both for the shipped checkpoint). Unturned, on the 8 test chairs, the row is the evaluation
# table's `f2c_unmerged` (`docs/results/bundled.json`, which the cell checks). A chair turned by 90° has its parts
# along the axes again, but the cuboids come at the places and orientations of an unturned chair, so 90° stays far
# below 0°. The count with the surplus stays at κ_min (γ is learned per latent and does not care about the
# heading), but the kept count moves with the angle: which cuboids end as specks depends on where the turned
# surface lies. The count is learned, the placement is not invariant.
# The network has only seen upright, front-facing shapes: each latent l_c^m learned *where* its part usually is
# (a template of the collection, which the paper names as what the latents give it) and predicts cuboids aligned
# with the training frame. Turned inputs get cuboids at the usual places and orientations, so CD grows and IoU
# falls. Rotational invariance (the paper's future work) or rotation augmentation in training would address it;
# notebook 10's `--up` option only fixes the up axis, not the heading.
#
# On the second question: merging runs after inference with a threshold θ_merge per category, and the ancestor
# codes (one bit per latent) exist to give merged cuboids a stable identity for co-segmentation; with n = κ_min
# latents they can take up to 2^n values. A merge learned as part of the loss would make the network predict the
# merged abstraction directly, keeping one latent per final cuboid and so one index per part, with no threshold to
# choose and no new indices.
