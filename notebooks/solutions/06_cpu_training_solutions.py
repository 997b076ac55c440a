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
# # 06 · Training on a CPU — solutions
#
# Exercises 1 and 4 read the shipped checkpoints and logs (no training). Exercise 2 trains a tiny run twice (seconds).
# Exercises 3 and 5 compare *small* runs of the cpu preset (100 instead of 500 epochs, Γ reaching κ_min at epoch 50):
# each was trained once with `fine2coarse.course.cached_run`, and its log and test-split summary are stored in
# `notebooks/solutions/cache/06_*.json`; the notebook reads them (set `RETRAIN = True` to train them again here,
# about 1–3 minutes each on 2 cores). A cache is only used when it was made with exactly the configuration asked for.
#
# **Runtime** (measured, 2 shared CPU cores, one torch thread): learner mode 10 s, fast mode (`F2C_FAST=1`) 11 s,
# both reading the cached runs; with no cache (or `RETRAIN = True`) training the four small runs took about 9 min.

# %% tags=["parameters"]
import os

FAST = os.environ.get("F2C_FAST", "0") == "1"
CATEGORY = "chair"
DATA = None        # None: the bundled data_samples/shapes
RETRAIN = False    # True: train the small runs of exercises 3 and 5 again instead of reading their cache

# %%
import json
from pathlib import Path

import numpy as np
import torch

from fine2coarse import course, vis
from fine2coarse.checkpoints import load_model
from fine2coarse.config import preset
from fine2coarse.data.dataset import PreparedDataset, ShapeDataset
from fine2coarse.diagnostics import summarize_abstraction
from fine2coarse.inference import predict_cuboid_sets
from fine2coarse.losses import samples_per_cuboid
from fine2coarse.metrics import shape_metrics
from fine2coarse.train import train

DATA = course.resolve(DATA, course.shapes_dir())
CACHE = Path(course.__file__).resolve().parents[1] / "notebooks" / "solutions" / "cache"
base = preset("cpu").override(["threads=1"])
test = ShapeDataset(DATA, split="test", num_points=base.num_points, num_volume_points=16, train=False, category=CATEGORY)
xs = torch.stack([test[i]["surface_points"] for i in range(len(test))])
labels = torch.stack([test[i]["surface_labels"] for i in range(len(test))])
prepared = PreparedDataset(DATA)
shapes = [prepared.load(r) for r in test.records]


def evaluate(model):
    """Test-split summary plus mean CD / IoU of the cuboids with γ > 0.5 (no merging), as JSON."""
    s = summarize_abstraction(model, xs, labels)
    sets = predict_cuboid_sets(model, [x.numpy() for x in xs])
    m = [shape_metrics(cs.existing(), shape, seed=0) for cs, shape in zip(sets, shapes)]
    keep = ("mean_cuboids", "mean_covering", "empty", "thin", "degenerate", "min_half_size", "purity")
    return {**{k: float(s[k]) for k in keep}, "cd": float(np.mean([x["cd"] for x in m])),
            "iou": float(np.mean([x["iou"] for x in m]))}


# %% [markdown]
# ## 1. The fixed-count baseline
#
# The shipped `chair_fixed_count.pt` is the same cpu preset trained with `schedule=constant` (Γ = κ_min from epoch 0),
# beside the fine-to-coarse `chair.pt`. Compare count, empty cuboids, part purity and the part table.

# %%
results = {}
for name, fixed in (("fine to coarse", False), ("fixed count", True)):
    model, cfg, meta = load_model(course.checkpoint(CATEGORY, fixed_count=fixed))
    s = summarize_abstraction(model, xs, labels)
    results[name] = s
    print(f"{name:15s} schedule {cfg.schedule:9s} {s['mean_cuboids']:.2f} cuboids, {s['mean_covering']:.2f} covering, "
          f"{s['empty']} empty, {s['degenerate']} degenerate, purity {s['purity']:.2f}")
    part_names = prepared.load(test.records[0])["part_names"]
    for index, counts in sorted(s["parts"].items(), key=lambda kv: -sum(kv[1]))[:4]:
        print(f"    latent {index:3d}: mostly {part_names[int(np.argmax(counts))]:6s} ({max(counts) / sum(counts):.0%} of "
              f"its {sum(counts)} points)")

# on the bundled test split the shipped checkpoints' summary (scripts/make_checkpoints.py --summaries) holds the same
summary = course.checkpoints_dir() / "summary.json"
if Path(DATA) == Path(course.shapes_dir()) and summary.is_file():
    shipped = json.loads(summary.read_text())
    for name, fixed in (("fine to coarse", False), ("fixed count", True)):
        recorded = shipped[CATEGORY + ("_fixed_count" if fixed else "")]
        for key in ("mean_cuboids", "mean_covering", "empty", "degenerate"):
            assert np.isclose(results[name][key], recorded[key]), (name, key, results[name][key], recorded[key])
f2c, fixed_count = results["fine to coarse"], results["fixed count"]
assert f2c["mean_covering"] > fixed_count["mean_covering"] and f2c["degenerate"] < fixed_count["degenerate"]
assert f2c["purity"] > fixed_count["purity"]

# %% [markdown]
# Expected output (shipped checkpoints, pre-trained on the variety corpus from fine to coarse and then held at κ_min;
# the 8 test chairs): both end with κ_min = 8 cuboids per chair, the same counts as the shipped checkpoints' summary
# (`data_samples/checkpoints/summary.json`, which the cell checks). Fine to coarse puts more of its cuboids on points
# (fewer empty), leaves fewer degenerate ones (plates standing in for thicker parts: thinner than half the points
# they cover) and gives purer parts; both have one latent per part among their largest (seat, back, legs). The
# cell asserts all three. Starting fine and ending coarse puts more of the cuboids to use, the paper's point ("This
# fine-to-coarse approach allows us to overcome local minima introduced through suboptimal initialization").
# Notebook 08 compares both on Chamfer distance and IoU (`docs/results.md`, "Bundled procedural test shapes": fine
# to coarse wins the chairs on both).

# %% [markdown]
# ## 2. Stop and resume
#
# Every random draw of an epoch comes from generators seeded by (seed, epoch, shape), and the checkpoint holds the
# optimiser, the scheduler and the pruning mask, so the resumed run is the uninterrupted one, bit for bit. A tiny
# configuration (4 epochs, a small network) shows it in seconds.

# %%
tiny = base.override(["epochs=4", "num_points=256", "num_volume_points=256", "num_centres=16", "num_neighbours=8",
                      "kappa_max=16", "primitive_samples=256", "warmup_epochs=1"])
OUT = course.outputs_dir("06_solutions")
train(tiny, OUT / "whole", data=DATA, category=CATEGORY, progress=False)
train(tiny, OUT / "part", data=DATA, category=CATEGORY, progress=False, stop_after=2)
train(tiny, OUT / "part", data=DATA, category=CATEGORY, progress=False, resume=True)
a = torch.load(OUT / "whole" / "checkpoint.pt", weights_only=True)["model"]
b = torch.load(OUT / "part" / "checkpoint.pt", weights_only=True)["model"]
same = all(torch.equal(a[k], b[k]) for k in a)
print("resumed run equals the uninterrupted one:", same)
assert same

# %% [markdown]
# ## 3. The paper's λ_abs = 1e-3 in a short run
#
# Two small runs of the cpu preset (100 epochs, so Γ reaches κ_min = 8 at epoch 50 and holds it), one with the
# preset's λ_abs = 0.03 and one with the paper's 1e-3.

# %%
small = base.override(["epochs=100"])
runs = {"λ_abs 0.03 (cpu preset)": course.cached_run("06_small_base", small, CATEGORY, CACHE, DATA, RETRAIN, evaluate),
        "λ_abs 1e-3 (paper)": course.cached_run("06_small_weak_abs", small.override(["lambda_abs=0.001"]), CATEGORY,
                                                CACHE, DATA, RETRAIN, evaluate)}
for name, r in runs.items():
    log = r["log"]
    print(f"{name}  ({'read from the cache' if r['cached'] else 'trained now'})")
    for rec in [log[i] for i in (0, 10, 25, 50, 75)] + [log[-1]]:
        print(f"   epoch {rec['epoch']:3d}  Γ {rec['target_count']:3d}  mean cuboids with γ > 0.5 {rec['mean_cuboids']:6.2f}"
              f"  active latents {rec['active_latents']:3d}")

fig = vis.new_figure((6.4, 3.4))
ax = fig.subplots()
for (name, r), color in zip(runs.items(), ("C0", "C3")):
    e = [x["epoch"] for x in r["log"]]
    ax.plot(e, [x["mean_cuboids"] for x in r["log"]], color=color, label=f"{name}: cuboids with γ > 0.5")
    ax.plot(e, [x["active_latents"] for x in r["log"]], color=color, ls=":", label=f"{name}: active latents")
ax.plot(e, [x["target_count"] for x in runs["λ_abs 0.03 (cpu preset)"]["log"]], "k", drawstyle="steps-post", label="Γ(φ)")
ax.set_xlabel("epoch")
ax.set_ylabel("cuboids")
ax.legend(fontsize=7)
fig

# %%
weak, strong = runs["λ_abs 1e-3 (paper)"]["log"][-1], runs["λ_abs 0.03 (cpu preset)"]["log"][-1]
print(f"end of the run: Γ = {weak['target_count']}; λ_abs 1e-3: {weak['mean_cuboids']:.2f} cuboids, "
      f"{weak['active_latents']} active latents; λ_abs 0.03: {strong['mean_cuboids']:.2f} cuboids, "
      f"{strong['active_latents']} active latents")
assert weak["mean_cuboids"] > weak["target_count"] + 1, "with the paper's weak λ_abs the count stays above Γ"
assert abs(strong["mean_cuboids"] - strong["target_count"]) < 1, "with λ_abs 0.03 the count follows Γ"

# %% [markdown]
# Expected output (the cached runs): with λ_abs = 1e-3 the count with γ > 0.5 does **not** follow Γ(φ). It rises to
# all 32 latents while Γ falls, and ends at 16.8 cuboids against Γ = 8, with not one latent pruned (32 active); with
# the preset's λ_abs = 0.03 it follows Γ down to 8.00 and pruning leaves 8 latents.
#
# Why *above* Γ and not below: the reconstruction loss does not push the γ down. In Eq. 3 the nearest existing cuboid
# of a point makes the expected distance small, so X→P rewards every cuboid that is the nearest one for some points
# for existing (notebook 04 computes ∂L/∂γ): L_rec prefers *more* cuboids, as the paper says ("L_rec is prone to
# maximizing the number of used primitives"). L_abs is the only term that asks for fewer, and with weight 1e-3 its
# gradient is small against λ_vol L_vol + λ_surf L_surf. Since pruning removes only latents whose γ < 0.01 on every
# training shape, nothing is pruned. The paper's ablation says the same of a weaker λ_abs: "setting a smaller λ_abs
# leads to an improved reconstruction quality at the cost of compactness. The network focuses mainly on minimizing the
# reconstruction error using more primitives" (10.00 cuboids with λ_abs = 1e-4 against 7.00). The paper's 1000 epochs
# over thousands of shapes give the weak term far more steps; the cpu preset raises λ_abs instead.

# %% [markdown]
# ## 4. J grows as cuboids are pruned
#
# The paper: "we do not use a fixed number of samples per primitive [...], but increase it anti-proportional to the
# number of remaining primitives". `losses.samples_per_cuboid(total, M)` gives J = ⌈total / M⌉ for the M active
# latents. From the shipped chair log:

# %%
import json

log = [json.loads(line) for line in (course.checkpoints_dir() / f"{CATEGORY}.log.jsonl").read_text().splitlines()]
model, cfg, _ = load_model(course.checkpoint(CATEGORY))
M = np.array([r["active_latents"] for r in log])
J = np.array([samples_per_cuboid(cfg.primitive_samples, m, cfg.min_samples_per_cuboid) for m in M])
fig = vis.new_figure((6.4, 3.0))
ax1 = fig.subplots()
ax1.plot(M, label="active latents M")
ax1.set_xlabel("epoch")
ax1.set_ylabel("M")
ax2 = ax1.twinx()
ax2.plot(J, color="C3", label="J per cuboid")
ax2.set_ylabel("J", color="C3")
fig.legend(loc="upper center", fontsize=8)
print(f"M from {M[0]} to {M[-1]}; J from {J[0]} to {J[-1]}; J·M stays in [{(J * M).min()}, {(J * M).max()}] "
      f"(total {cfg.primitive_samples})")
assert np.all(J * M >= cfg.primitive_samples) and np.all(J * M < cfg.primitive_samples + M)
fig

# %% [markdown]
# Expected: M falls from κ_max = 32 to the latents that survive pruning and J rises in proportion, so J·M, the number of
# samples drawn on all cuboids together, stays at 1024 (up to rounding): a constant sample density per shape.

# %% [markdown]
# ## 5. A real ablation: L_surf only and L_vol only
#
# The paper's ablation table (planes): L_rec = L_surf gives 17.3 cuboids, CD 0.058, IoU 0.0 % ("degenerate
# primitives, which approximate the surface shape with thin lines"); L_rec = L_vol gives 7.00, 0.032, 51.3 %; both
# together 7.00, 0.024, 61.1 %. The same three small runs here (chairs, λ_vol = 0 or λ_surf = 0):

# %%
ablation = {"L_surf + L_vol": runs["λ_abs 0.03 (cpu preset)"],
            "L_surf only": course.cached_run("06_small_surf_only", small.override(["lambda_vol=0"]), CATEGORY, CACHE,
                                             DATA, RETRAIN, evaluate),
            "L_vol only": course.cached_run("06_small_vol_only", small.override(["lambda_surf=0"]), CATEGORY, CACHE,
                                            DATA, RETRAIN, evaluate)}
print(f"{'L_rec':15s} {'Num':>6s} {'covering':>9s} {'thin':>5s} {'degen.':>6s} {'CD':>7s} {'IoU%':>6s}")
for name, r in ablation.items():
    x = r["result"]
    print(f"{name:15s} {x['mean_cuboids']:6.2f} {x['mean_covering']:9.2f} {x['thin']:5.0f} {x['degenerate']:6.0f} "
          f"{x['cd']:7.4f} {100 * x['iou']:6.1f}")

# %% [markdown]
# Expected output (the cached runs, 8 test chairs, no merging):
#
# | L_rec | Num | covering | thin | degenerate | CD | IoU % |
# |---|---|---|---|---|---|---|
# | L_surf + L_vol | 8.00 | 7.25 | 4 | 1 | 0.0285 | 33.3 |
# | L_surf only | 8.00 | 8.00 | 8 | 8 | 0.0394 | 9.2 |
# | L_vol only | 8.00 | 7.25 | 0 | 0 | 0.0369 | 19.9 |
#
# As in the paper: without L_vol the cuboids degenerate (all 8 "degenerate" ones are sheets, thinner than half the
# points they cover: "degenerate primitives, which approximate the surface shape with thin lines") and the IoU
# collapses (9.2 %, the paper's 0.0 %), because nothing asks a cuboid to fill the inside of a part (notebook 04's
# plates-versus-solid experiment). Without L_surf nothing degenerates but "the cuboids reconstruct the surface less
# accurately" (CD 0.037 against 0.029). Both together are best on CD and IoU. These are single small runs (100 epochs,
# 32 training chairs), so differences of a few per cent are noise; the orderings above are not.
