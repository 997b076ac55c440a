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
# Every exercise trains; FAST (the tests) shrinks the runs to seconds, which shows the mechanics but not the results.
# With FAST = False each run is the cpu preset on one category (minutes each).

# %% tags=["parameters"]
import os

FAST = os.environ.get("F2C_FAST", "0") == "1"
CATEGORY = "chair"
DATA = "../../data_samples/shapes"
OUT = "../../outputs/notebook_06_solutions"

# %%
from pathlib import Path

import torch

from fine2coarse.config import preset
from fine2coarse.data.dataset import ShapeDataset
from fine2coarse.inference import load_model, summarize_abstraction
from fine2coarse.train import read_log, train

base = preset("cpu")
if FAST:
    base = base.override(["epochs=4", "num_points=256", "num_volume_points=256", "num_centres=16", "num_neighbours=8",
                          "kappa_max=16", "primitive_samples=256", "warmup_epochs=1"])
test = ShapeDataset(DATA, split="test", num_points=base.num_points, num_volume_points=16, train=False, category=CATEGORY)
xs = torch.stack([test[i]["surface_points"] for i in range(len(test))])
labels = torch.stack([test[i]["surface_labels"] for i in range(len(test))])


def run(name, cfg, **kw):
    train(cfg, Path(OUT) / name, data=DATA, category=CATEGORY, progress=False, **kw)
    model, _, _ = load_model(Path(OUT) / name / "checkpoint.pt")
    return model, read_log(Path(OUT) / name)


# %% [markdown]
# ## 1. The fixed-count baseline
#
# `schedule=constant` asks for κ_min cuboids from the first epoch. Compare count and part purity on the test split.

# %%
f2c, _ = run("f2c", base)
fixed, _ = run("fixed", base.override(["schedule=constant"]))
for name, model in (("fine to coarse", f2c), ("fixed count", fixed)):
    s = summarize_abstraction(model, xs, labels)
    print(f"{name:15s} {s['mean_cuboids']:.2f} cuboids, {s['mean_covering']:.2f} covering, {s['empty']} empty, "
          f"{s['degenerate']} degenerate, purity {s['purity']:.2f}")

# %% [markdown]
# ## 2. Stop and resume
#
# Every random draw of an epoch comes from generators seeded by (seed, epoch, shape), and the checkpoint holds the
# optimiser, the scheduler and the pruning mask, so the resumed run is the uninterrupted one, bit for bit.

# %%
train(base, Path(OUT) / "part", data=DATA, category=CATEGORY, progress=False, stop_after=2)
train(base, Path(OUT) / "part", data=DATA, category=CATEGORY, progress=False, resume=True)
a = torch.load(Path(OUT) / "f2c" / "checkpoint.pt", weights_only=True)["model"]
b = torch.load(Path(OUT) / "part" / "checkpoint.pt", weights_only=True)["model"]
same = all(torch.equal(a[k], b[k]) for k in a)
print("resumed run equals the uninterrupted one:", same)
assert same

# %% [markdown]
# ## 3. The paper's λ_abs = 1e-3 in a short run
#
# Eq. 3 gives the "no cuboid exists" case a cost of 0, and Eq. 1 weights every cuboid's distances by γ: the
# reconstruction terms alone push all γ down. L_abs pulls the Γ(φ) largest back up, but with weight 1e-3 its gradient
# is far smaller than that of λ_vol L_vol + λ_surf L_surf, so within a few hundred steps the count with γ > 0.5 does
# not track Γ(φ) (it drops below it early). The paper's 1000 epochs over thousands of shapes give the weak term far more
# steps to act; the cpu preset raises λ_abs instead.

# %%
_, log = run("weak_abs", base.override(["lambda_abs=0.001"]))
for r in log[:: max(1, len(log) // 8)] + [log[-1]]:
    print(f"epoch {r['epoch']:4d}  Γ {r['target_count']:3d}  mean cuboids {r['mean_cuboids']:6.2f}")
