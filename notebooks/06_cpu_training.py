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
# # 06 · Training on a CPU: from many cuboids to few
#
# **What you will understand.** What one training run of fine2coarse does epoch by epoch: the loss terms fall, the
# target function Γ(φ) lowers the number of cuboids the abstraction loss asks for, latents that no shape uses any more
# are pruned, and at the end a handful of cuboids remain that follow the parts of the shapes, with the same latent
# (the same colour) for the same part across the collection.
#
# **What it builds on.** 01 (Γ(φ)), 03 (the prepared collections), 04 (the loss terms) and 05 (the network).
#
# **Paper.** *Loss Formulation* (L = λ_vol L_vol + λ_surf L_surf + λ_abs L_abs, the pruning of latents with γ < 0.01
# at the end of every epoch) and *Hyper-Parameters* (AdamW, cosine annealing with warm-up, half-cos Γ from κ_max to
# κ_min, κ_min = 10 for chairs).
#
# The `cpu` preset is a smaller network and a shorter run than the paper's (the table below), so that one category
# trains in minutes on two cores. By default this notebook **loads the shipped checkpoint and its training log**
# (`data_samples/checkpoints/`; `docs/training.md` gives the recipe). The shipped network went from fine to coarse on
# the procedural *variety corpus* (512 shapes per category, re-sampled every epoch) and was then trained on with Γ
# held at κ_min, so its log has one record per epoch of both stages (those of the second carry `"stage": "hold"`).
# Set `TRAIN = True` to train the plain cpu preset live on the 32 bundled training shapes instead (minutes).
#
# **Runtime** (measured, 2 shared CPU cores, one torch thread): learner mode 23 s (loading the
# shipped run; the live section trains 20 epochs), fast mode (`F2C_FAST=1`) 13 s; `TRAIN = True` trains the full preset
# on the bundled shapes (minutes more).

# %% tags=["parameters"]
import os

FAST = os.environ.get("F2C_FAST", "0") == "1"  # tests set F2C_FAST=1: a live run (if any) is tiny
TRAIN = False                                   # True: train the cpu preset live (minutes) instead of loading
CATEGORY = "chair"                              # chair, table, airplane or human
DATA = None                                     # None: the bundled data_samples/shapes
CHECKPOINTS = None                              # None: the shipped data_samples/checkpoints
RUN = None                                      # None: outputs/notebook_06_run beside data_samples/

# %%
from fine2coarse import course  # every path through the package, whatever folder the kernel starts in

DATA = course.resolve(DATA, course.shapes_dir())
CHECKPOINTS = course.resolve(CHECKPOINTS, course.checkpoints_dir())
RUN = course.output(RUN, "notebook_06_run")

# %%
import json
from pathlib import Path

import numpy as np
import torch

from fine2coarse import vis
from fine2coarse.checkpoints import load_model
from fine2coarse.config import preset
from fine2coarse.data.dataset import PreparedDataset, ShapeDataset
from fine2coarse.diagnostics import summarize_abstraction
from fine2coarse.inference import predict_cuboid_sets
from fine2coarse.snapshots import SnapshotRecorder, load_snapshots
from fine2coarse.train import read_log, train

torch.manual_seed(0)

# %% [markdown]
# ## The cpu preset next to the paper's
#
# Everything that differs from the paper. The loss is the paper's; what changes is the size of the network and of the
# point sets, the number of latents κ_max, the run length, and choices explained beside the preset in `config.py`: a
# stronger abstraction weight λ_abs (a run of a few thousand steps needs it for the count to follow Γ), Γ falling over
# the first half of training (`schedule_span`) so the final cuboids have epochs to settle, larger random latents
# (`latent_init_std`), the exact X→P distance, and κ_min = 8 for chairs instead of the paper's 10 (the procedural
# chairs have fewer parts than ShapeNet's; `docs/results.md#the-cpu-preset`). `config.py` says why beside each value.
#
# The "paper" column is `preset("paper")`. The paper states most of its values (2048 input points, N = 128 centres,
# K = 32 neighbours, width 128, two ViTs of 6 layers, κ_max = 128, κ_min = 7 and 10 for chairs, λ_abs, 1000
# epochs, batch 16); the rows marked *not stated* are the project's readings, where the paper gives no number.

# %%
paper, cpu = preset("paper").to_dict(), preset("cpu").to_dict()
# Values of preset("paper") that the paper never gives (the DECISION notes of config.py say why these).
NOT_STATED = {
    "num_volume_points": "the size of X_V is not given",
    "patch_hidden": "'a small PointNet'; 3DILG's 256 hidden channels",
    "latent_init_std": "the latents are 'random vectors'; their scale is not given",
    "primitive_samples": "a constant sample density; its total M·J is not given",
}
note = {k: f" <i>(not stated: {why})</i>" for k, why in NOT_STATED.items()}
rows = "".join(f"<tr><td>{k}</td><td>{paper[k]}{note.get(k, '')}</td><td>{cpu[k]}</td></tr>"
               for k in paper if paper[k] != cpu[k])
from IPython.display import HTML, display  # noqa: E402

display(HTML(f"<table><tr><th>key</th><th>paper</th><th>cpu</th></tr>{rows}</table>"))

# %% [markdown]
# ## What one epoch computes: Γ(φ), J ∝ 1/M and pruning, in the paper's words
#
# **The count.** *"To control the number of primitives we define a target function Γ(φ) ∈ ℝ"*, with
# *"φ = epoch_cur / epoch_max"* and the paper's default half-cos (notebook 01):
#
# $$\Gamma(\phi) = \kappa_{min} + (\kappa_{max} - \kappa_{min}) \cdot \big(\cos(\tfrac{\pi}{2} + \tfrac{\pi}{2} \phi) + 1\big)$$
#
# → `schedules.target_count(φ, "half-cos", κ_max, κ_min)`, rounded by `schedules.integer_count` for L_abs.
# **Departure (cpu preset):** Γ is read at φ' = min(φ / span, 1) with `schedule_span = 0.5`
# (`schedules.schedule_progress`), so the count reaches κ_min half-way and the final cuboids have the second half of
# a short run to settle. With span = 1 (the paper, `preset("paper")`) φ' = φ.
#
# **Samples per cuboid.** *"we do not use a fixed number of samples per primitive as [Paschalidou et al.], but
# increase it anti-proportional to the number of remaining primitives. This allows us to keep a constant sample
# density throughout the training"*:
#
# $$J = \Big\lceil \frac{J_{total}}{M} \Big\rceil \ \propto\ \frac{1}{M}$$
#
# for the M active latents → `losses.samples_per_cuboid(cfg.primitive_samples, M)` (J_total = `primitive_samples`,
# 1024 in the cpu preset; exercise 4 follows J through the shipped run).
#
# **Pruning.** *"we restrict the number of processed cuboids by masking out l_c^m with γ_c^m < 0.01 in every
# prediction at the end of each epoch"*:
#
# $$\text{keep } l_c^m \iff \max_{\text{training shapes of the epoch}} \gamma_m \ \ge\ 0.01$$
#
# → `train.prune_decision(max_gamma, cfg.prune_threshold, κ_min)` and `Fine2CoarseNet.prune`. fine2coarse reads
# "in every prediction" as *on every training shape* (a latent goes only when no shape uses it) and never prunes
# below κ_min latents.
#
# **The loss of a batch** is notebook 04's $\mathcal{L} = \lambda_{vol}\mathcal{L}_{vol} + \lambda_{surf}\mathcal{L}_{surf}
# + \lambda_{abs}\mathcal{L}_{abs}$ (`losses.total_loss`), optimised with AdamW, a linear warm-up and cosine
# annealing (`train.lr_factor`): *"trained for 1000 epochs with a batch size of 16 using AdamW with a learning rate
# of 1e-3 and a cosine annealing scheduler with warm-up for the first 5 epochs"*. The cpu preset keeps the optimiser
# and the warm-up, and shortens the rest (the table above).

# %% [markdown]
# ## Train live, or load the shipped run
#
# A live run calls `fine2coarse.train.train` (the same function as `fine2coarse train`), with a callback called after
# every epoch. `SnapshotRecorder` is such a callback: at a few epochs it predicts the cuboids of the first test shape and
# writes them to `RUN/snapshots.json` (`fine2coarse train --snapshots 6` does the same): the snapshots from fine to
# coarse. In FAST mode (the tests) a live run is tiny and only shows the machinery.

# %%
ckpt_path = Path(CHECKPOINTS) / f"{CATEGORY}.pt"
live = TRAIN or not ckpt_path.is_file()
test_set = ShapeDataset(DATA, split="test", num_points=preset("cpu").num_points, num_volume_points=16, train=False,
                        category=CATEGORY)
snap_points = test_set[0]["surface_points"].numpy()

if live:
    cfg = preset("cpu")
    if FAST:
        cfg = cfg.override(["epochs=4", "num_points=256", "num_volume_points=256", "num_centres=16",
                            "num_neighbours=8", "kappa_max=16", "primitive_samples=256", "warmup_epochs=1"])
        test_set = ShapeDataset(DATA, split="test", num_points=cfg.num_points, num_volume_points=16, train=False,
                                category=CATEGORY)
        snap_points = test_set[0]["surface_points"].numpy()
    snap_path = Path(RUN) / "snapshots.json"
    recorder = SnapshotRecorder.first_test_shape(snap_path, DATA, cfg, CATEGORY, count=6)
    monitor = vis.TrainingMonitor(every=max(1, cfg.epochs // 50), also=recorder, title=f"{CATEGORY}, live")
    train(cfg, RUN, data=DATA, category=CATEGORY, on_epoch_end=monitor, progress=False)
    monitor.show()
    log = read_log(RUN)
    model, cfg, meta = load_model(Path(RUN) / "checkpoint.pt")
else:
    log = [json.loads(line) for line in (Path(CHECKPOINTS) / f"{CATEGORY}.log.jsonl").read_text().splitlines()]
    snap_path = Path(CHECKPOINTS) / f"{CATEGORY}.snapshots.json"
    model, cfg, meta = load_model(ckpt_path)
_, snapshots = load_snapshots(snap_path)  # [(epoch, integer Γ of that epoch, CuboidSet of all active latents)]
print(f"{'trained live' if live else 'loaded'}: {meta['epoch']} epochs on {meta['category']}, "
      f"{int(model.active.sum())} of {cfg.kappa_max} latents active, "
      f"{sum(r['seconds'] for r in log):.0f} s of training")

# %% [markdown]
# ## The loss terms
#
# One line of `RUN/log.jsonl` per epoch holds the mean of every loss term over the epoch's batches. L_abs jumps up
# whenever Γ asks for one cuboid fewer (a cuboid that was a target 1 becomes a target 0), then falls again.
# Where the shipped log's second stage begins, the learning rate is back at its peak, so the loss jumps once and then
# falls below where the first stage ended.

# %%
epochs = [r["epoch"] for r in log]
fig = vis.new_figure((9, 3.5))
ax1, ax2 = fig.subplots(1, 2)
for key in ("loss", "L_surf", "L_vol", "L_abs"):
    ax1.plot(epochs, [r[key] for r in log], label=key)
ax1.set_yscale("log")
ax1.set_xlabel("epoch")
ax1.legend()
ax1.set_title("loss terms (epoch means)")
for key in ("surf_p_to_x", "surf_x_to_p", "vol_p_to_x", "vol_x_to_p"):
    ax2.plot(epochs, [r[key] for r in log], label=key)
ax2.set_yscale("log")
ax2.set_xlabel("epoch")
ax2.legend()
ax2.set_title("both directions of L_surf and L_vol")
fig

# %% [markdown]
# ## The cuboid count against Γ(φ)
#
# Three curves: the integer Γ(φ) the abstraction loss asks for, the mean number of cuboids with γ > 0.5 on the training
# shapes, and the number of active latents (those not pruned yet). The mean count follows Γ closely; pruning trails
# behind, because a latent is only pruned when its γ is below 0.01 on *every* training shape of the epoch. In the
# shipped chair run all three reach κ_min = 8 during the first stage and stay there.

# %%
fig = vis.new_figure((6.4, 3.6))
ax = fig.subplots()
ax.plot(epochs, [r["target_count"] for r in log], drawstyle="steps-post", label="Γ(φ) (integer)")
ax.plot(epochs, [r["mean_cuboids"] for r in log], label="mean cuboids with γ > 0.5")
ax.plot(epochs, [r["active_latents"] for r in log], label="active latents")
ax.set_xlabel("epoch")
ax.set_ylabel("cuboids")
ax.legend()
fig

# %% [markdown]
# ## From fine to coarse
#
# The same test shape at the epochs the run recorded, all cuboids with γ > 0.5, coloured by their global latent
# index. Move the slider through the snapshots: early on many small cuboids reconstruct the shape; at the end a few
# remain, each covering a part. The shipped snapshots cover the first stage (from fine to coarse); the final cuboids
# (below) are those of the shipped checkpoint.
#
# The snapshots are drawn into one PyVista view (`vis.live_scene`): every slider move replaces its cuboids. With
# `make lab` (PyVista's trame backend) the view is live: turn and zoom it with the mouse, and the slider steps
# through the epochs inside the view you turned. Under the static backend (the headless tests) each move shows a new
# PNG of the same view.

# %%
def snapshot_view(pl, snapshot):
    """Draw snapshot number `snapshot` (its cuboids with γ > 0.5 over the test shape's points) into `pl`."""
    epoch, count, cs = snapshots[snapshot]
    kept = cs.existing()
    vis.cuboid_plotter(kept, points=snap_points, point_size=2, opacity=0.9, plotter=pl,
                       title=f"epoch {epoch}: Gamma {count}, {len(kept)} cuboids")
    return f"<p>epoch {epoch}: Γ = {count}, {len(kept)} cuboids with γ > 0.5</p>"


snapshot_scene = vis.live_scene(snapshot_view, snapshot=vis.int_slider("snapshot", 0, len(snapshots) - 1, 0),
                                window_size=(480, 400), title=f"the recorded snapshots of the run ({len(snapshots)}, "
                                                              f"epochs {snapshots[0][0]} to {snapshots[-1][0]})")
snapshot_scene

# %%
probe = vis.live_scene(snapshot_view, snapshot=vis.int_slider("snapshot", 0, len(snapshots) - 1, 0),
                       window_size=(480, 400), live=False)  # always PNGs: a check, not a second live view
first = probe.pngs[0]
probe.set(snapshot=len(snapshots) - 1)
assert probe.pngs[0] != first, "the first and the last snapshot differ"
assert str(snapshots[-1][0]) in probe.text, "the numbers follow the slider"

# %% [markdown]
# ## Watch a run live
#
# A short run of the cpu preset (20 epochs here, a few epochs of a tiny network in the fast mode of the tests)
# with `vis.TrainingMonitor` as the epoch callback: the loss terms and the cuboid count against Γ(φ) are redrawn
# while it trains. (20 epochs only show the start: the count rising to where Γ allows, L_abs starting to pull it
# down; the shipped network is the same preset trained far longer on the variety corpus.)

# %%
live_cfg = preset("cpu").override(["epochs=20", "threads=1"])
if FAST:
    live_cfg = live_cfg.override(["epochs=3", "num_points=256", "num_volume_points=256", "num_centres=16",
                                  "num_neighbours=8", "kappa_max=16", "primitive_samples=256", "warmup_epochs=1"])
live_monitor = vis.TrainingMonitor(every=2, title=f"{CATEGORY}, {live_cfg.epochs} epochs")
train(live_cfg, course.output(None, "notebook_06_live"), data=DATA, category=CATEGORY, on_epoch_end=live_monitor,
      progress=False)
live_monitor.show()
assert len(live_monitor.records) == live_cfg.epochs and live_monitor.redraws >= 2

# %% [markdown]
# ## Where the run ends: the test split
#
# The paper ends with about κ_min cuboids per shape, none of them degenerate, each following a part. We check all
# three on the **test** shapes (never seen in training). `summarize_abstraction` gives every surface point to its
# nearest existing cuboid (γ > 0.5) and counts
# - the cuboids with γ > 0.5, and those of them that **cover** points; an **empty** one is the nearest cuboid of
#   fewer than 1 % of the shape's points: it abstracts nothing;
# - **thin** cuboids (smallest half-size at most twice the head's floor): real for thin parts such as a sled's tubes;
# - **degenerate** cuboids: thin ones that are less than half as thick as the points they cover, a flat plate standing
#   in for a thicker part (what the paper's surface-only ablation produces);
#
# and which ground-truth parts each global latent covers.

# %%
items = [test_set[i] for i in range(len(test_set))]
xs = torch.stack([it["surface_points"] for it in items])
labels = torch.stack([it["surface_labels"] for it in items])
summary = summarize_abstraction(model, xs, labels)
kappa_min = cfg.kappa_min_for(CATEGORY)
print(f"{len(items)} test shapes: {summary['mean_cuboids']:.2f} cuboids with γ > 0.5 on average "
      f"(κ_min = {kappa_min}), per shape {summary['counts']}")
print(f"{summary['mean_covering']:.2f} of them cover points; of all {sum(summary['counts'])} cuboids {summary['empty']} are "
      f"empty, {summary['thin']} thin, {summary['degenerate']} degenerate; smallest half-size {summary['min_half_size']:.3f}")
print(f"part purity (points whose cuboid's majority part is their own part): {summary['purity']:.2f}")
part_names = PreparedDataset(DATA).load(test_set.records[0])["part_names"]
rows = ""
for index, counts in sorted(summary["parts"].items(), key=lambda kv: -sum(kv[1])):
    total = sum(counts)
    main = int(np.argmax(counts))
    share = ", ".join(f"{part_names[i]} {c / total:.0%}" for i, c in enumerate(counts) if c)
    rows += f"<tr><td>{index}</td><td>{total}</td><td><b>{part_names[main]}</b></td><td>{share}</td></tr>"
display(HTML(f"<table><tr><th>latent</th><th>points</th><th>mostly</th><th>parts</th></tr>{rows}</table>"))

# %% [markdown]
# **What the shipped network does.** Every test chair keeps exactly κ_min = 8 cuboids, but only 7.25 of them cover
# points on average; the others are empty: L_abs keeps κ_min cuboids alive, and Eq. 1 weights a cuboid by its area,
# so a surplus cuboid that has shrunk costs almost nothing (at inference the package discards these specks by
# default, notebook 07). Few are degenerate. Tables end with 7 cuboids, 5.75 covering; planes and humans keep all 7
# covering (`data_samples/checkpoints/summary.json` holds these counts).
# A collection's κ_min is a choice about its parts: `kappa_min_by_category` sets it per category.
#
# Four test shapes side by side: the same colour is the same latent l_c^m, so the same part gets the same colour.

# %%
sets = predict_cuboid_sets(model, [it["surface_points"].numpy() for it in items[:4]])
for i, cs in enumerate(sets):
    vis.cuboid_plotter(cs.existing(), points=items[i]["surface_points"].numpy(), point_size=2, window_size=(320, 280),
                       title=test_set.records[i]["source"]).show()

# %% [markdown]
# ## The fixed-count baseline
#
# The paper's point is that starting fine and ending coarse beats training with κ_min cuboids from the start. The same
# preset with `schedule=constant` (Γ = κ_min from epoch 0, then held there like the shipped network) is shipped beside
# the fine-to-coarse checkpoint as `<category>_fixed_count.pt`. Here is the same summary for it; notebook 08 compares
# both on Chamfer distance and IoU. On the test chairs fine to coarse puts more of its cuboids to use, leaves fewer
# degenerate ones and gives purer parts (the two lines below).

# %%
fixed_path = Path(CHECKPOINTS) / f"{CATEGORY}_fixed_count.pt"
if fixed_path.is_file():
    fixed_model, fixed_cfg, _ = load_model(fixed_path)
    fixed = summarize_abstraction(fixed_model, xs, labels)
    for name, s in (("fixed count", fixed), ("fine to coarse", summary)):
        print(f"{name:15s} {s['mean_cuboids']:.2f} cuboids, {s['mean_covering']:.2f} covering, {s['empty']} empty, "
              f"{s['degenerate']} degenerate, purity {s['purity']:.2f}")
else:
    print(f"{fixed_path}: not shipped (`python scripts/make_checkpoints.py` makes it)")

# %% [markdown]
# ## Departures from the paper
#
# What this lesson's training reads or changes where the paper is vague (the DECISION notes of `config.py`,
# `transformer.py`, `diagnostics.py`):
#
# - **The "paper" column** is `preset("paper")`; its values marked *not stated* above are readings: "the paper only
#   says 'a small PointNet'; 3DILG uses 256 hidden channels", "the paper's latents are 'random vectors'; their scale
#   is not given", "the paper keeps the sample density constant; we keep M_active * J = this total".
# - **The cpu preset** is smaller and shorter, with λ_abs raised, `latent_init_std` larger, the exact X→P distance
#   and κ_min = 8 for chairs (the preset's comment in `config.py` says why).
# - **Schedule span**: "1.0 is the paper (Gamma reaches kappa_min at the last epoch). A smaller span lets Gamma fall
#   over that fraction of training and then holds kappa_min"; the cpu preset uses it.
# - **Steps instead of epochs**: "a budget of optimisation steps instead of epochs, so that a collection of 50 or
#   500 shapes trains in the same time."
# - **Half-size floor**: "the paper's head (from CAS) uses a bare sigmoid; we add this floor to every half-size so
#   that no cuboid degenerates to zero area or volume."
# - **Optimiser and regularisation**: "the paper does not give AdamW's weight decay; PyTorch's default 0.01", and
#   "no dropout and no drop-path. The paper gives none".
# - **Judging a run** (`diagnostics`): empty, thin and degenerate cuboids are the project's rules for "about κ_min
#   cuboids, none degenerate, each a part"; the fit along a run is L_rec, "without lambda_abs L_abs, which depends
#   on the count".

# %% [markdown]
# ## Summary
#
# - One epoch: Γ(φ) gives the count for L_abs, AdamW steps with a warm-up + cosine learning rate, then latents with
#   γ < 0.01 on every training shape are pruned (never below κ_min); `RUN/log.jsonl` and an atomic `checkpoint.pt`
#   are written, and `--resume` continues bit for bit.
# - The count with γ > 0.5 follows Γ(φ); the shapes end near κ_min cuboids, and each global latent tends to cover the
#   same part in every shape.
# - The cpu preset is the paper's method at a small scale; `preset("paper")` is the paper's configuration for a GPU.
#
# ## Exercises
#
# Graded ★ (a few lines) to ★★★ (a small study).
#
# 1. ★ Compare the shipped fixed-count baseline (`<category>_fixed_count.pt`: the same preset with `schedule=constant`)
#    with the fine-to-coarse checkpoint: counts, empty cuboids, part purity and the part table.
# 2. ★★ Stop a live run after a few epochs (`stop_after=2`) and continue it with `resume=True`. Check that the weights
#    equal those of an uninterrupted run.
# 3. ★★ Lower λ_abs to the paper's 1e-3 (`cfg.override(["lambda_abs=0.001"])`) in a small run (100 epochs) and compare
#    with the same run at the preset's 0.03: does the count still follow Γ(φ)? Above or below it, and why (think of
#    what Eq. 3 rewards)? What does the paper's ablation say about a weaker λ_abs?
# 4. ★★ J grows as cuboids are pruned: from the shipped log, compute J = `losses.samples_per_cuboid(primitive_samples, M)`
#    for the active latents M of every epoch, plot it, and check that J·M stays at the total (a constant density).
# 5. ★★★ A real ablation: train the small run with L_surf only (`lambda_vol=0`) and with L_vol only (`lambda_surf=0`) and
#    compare Num, thin/degenerate cuboids, CD and IoU with the paper's ablation table.
#
# Solutions: `notebooks/solutions/06_cpu_training_solutions.py`.
