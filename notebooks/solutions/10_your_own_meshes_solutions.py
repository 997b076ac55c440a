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
# # 10 · Your own meshes: solutions
#
# Solutions to the exercises of `10_your_own_meshes`. This notebook makes its own demo folder, dataset and network
# (the shipped checkpoint, or a short training run) under its own `WORK` folder, so it runs on its own.
#
# **Runtime** (measured on 2 CPU cores shared with other work, one torch thread: `docs/results/course_times.json`):
# learner mode 38 to 60 s, fast mode (`F2C_FAST=1`) 26 to 45 s.

# %% tags=["parameters"]
import os

FAST = os.environ.get("F2C_FAST", "0") == "1"  # tests set F2C_FAST=1: a few shapes, a few epochs
CATEGORY = "chair"
WORK = None  # None: outputs/10_your_own_meshes_solutions beside data_samples/
CHECKPOINTS = None  # None: the shipped data_samples/checkpoints
EPOCHS = 3 if FAST else 150                     # training epochs when there is no shipped checkpoint
DEMO_SHAPES = 5 if FAST else 24
SAMPLES = 2000 if FAST else 20000               # points sampled on each mesh in exercise 3

# %%
from fine2coarse import course  # every path through the package, whatever folder the kernel starts in

WORK = course.output(WORK, "10_your_own_meshes_solutions")
CHECKPOINTS = course.resolve(CHECKPOINTS, course.checkpoints_dir())

# %%
import shlex
from pathlib import Path

import numpy as np
import torch

from fine2coarse.cli import main as fine2coarse_main
from fine2coarse.cuboids import CuboidSet
from fine2coarse.data.export import write_mesh
from fine2coarse.data.generators import generate_shape
from fine2coarse.data.io import load_mesh
from fine2coarse.geometry import corners, point_cuboid_distance

work = Path(WORK)


def fine2coarse(*args):
    argv = [str(a) for a in args]
    print("$ fine2coarse " + " ".join(shlex.quote(a) for a in argv))
    rc = fine2coarse_main(argv)
    if rc != 0:
        raise RuntimeError(f"fine2coarse {argv[0]} failed with exit status {rc}")


# The demo folder of the notebook (y up, millimetres, off-centre) and a network.
src = work / "demo_meshes"
src.mkdir(parents=True, exist_ok=True)
rng = np.random.default_rng(0)
for i in range(DEMO_SHAPES):
    shape = generate_shape(CATEGORY, seed=7, index=i)
    write_mesh(src / f"{CATEGORY}_{i:02d}.ply", shape.vertices * 1000.0 + rng.uniform(-500, 500, 3), shape.faces)
fine2coarse("prepare", src, "--out", work / "dataset", "--category", CATEGORY, "--no-occupancy", "--quiet")
checkpoint = Path(CHECKPOINTS) / f"{CATEGORY}.pt"
if not checkpoint.is_file():
    fine2coarse("train", "--config", "cpu", "--data", work / "dataset", "--out", work / "run", "--category", CATEGORY,
                "--set", f"epochs={EPOCHS}", "--no-progress")
    checkpoint = work / "run" / "checkpoint.pt"
print("checkpoint:", checkpoint)

# %% [markdown]
# ## 1. A z-up folder
#
# Turn every mesh so that +z is up: (x, y, z) → (x, −z, y), a rotation by 90° about x. Prepared with `--up z`, each
# shape is turned back to +y up (R_up: (x, y, z) → (x, z, −y)) before the network sees it, and the dataset keeps
# R_up, so `abstract DATASET --frame original` turns the cuboids back into the z-up frame of the files.
#
# (A z-up file given *directly* to `abstract` would be read as +y up, and the network would see the chair lying on
# its back. Hence the dataset route for z-up meshes.)

# %%
zup = work / "demo_meshes_zup"
zup.mkdir(parents=True, exist_ok=True)
for p in sorted(src.glob("*.ply")):
    raw = load_mesh(p, labels=False)
    write_mesh(zup / p.name, raw.vertices[:, [0, 2, 1]] * [1, -1, 1], raw.faces)
fine2coarse("prepare", zup, "--out", work / "dataset_zup", "--category", CATEGORY, "--up", "z", "--no-occupancy",
            "--quiet")
fine2coarse("abstract", "--checkpoint", checkpoint, work / "dataset_zup", "--out", work / "cuboids_zup",
            "--frame", "original", "--overwrite", "--no-progress")
fine2coarse("abstract", "--checkpoint", checkpoint, work / "dataset", "--out", work / "cuboids_yup",
            "--frame", "original", "--overwrite", "--no-progress")

# %% [markdown]
# Check: the cuboids of a z-up file lie where its mesh is, and they are the y-up file's cuboids turned by the same
# rotation (up to the sampling: both datasets sampled their points with the same seed from the same surface, turned).

# %%
to_zup = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # (x, y, z) -> (x, -z, y)
for p in sorted(zup.glob("*.ply"))[:3]:
    mesh = load_mesh(p, labels=False).vertices
    cz = CuboidSet.load_json(work / "cuboids_zup" / f"{p.stem}.json")
    cy = CuboidSet.load_json(work / "cuboids_yup" / f"{p.stem}.json")
    box = corners(*cz.tensors()).reshape(-1, 3).numpy()
    common = sorted(set(cz.index.tolist()) & set(cy.index.tolist()))
    tz = cz.translation[[cz.index.tolist().index(m) for m in common]]
    ty = cy.translation[[cy.index.tolist().index(m) for m in common]] @ to_zup.T
    print(f"{p.stem}: mesh z range {mesh[:, 2].min():7.1f} .. {mesh[:, 2].max():7.1f}, "
          f"cuboid corners z range {box[:, 2].min():7.1f} .. {box[:, 2].max():7.1f}; "
          f"centres vs the turned y-up centres: max difference {np.abs(tz - ty).max():.2f}"
          f" (shape diagonal {np.linalg.norm(np.ptp(mesh, 0)):.0f})")

# %% [markdown]
# ## 2. How many cuboids?
#
# On the command line `--merge-threshold 0` (or any value <= 0) is a switch that turns merging off and keeps every
# cuboid with γ > 0.5. It does not mean θ_merge = 0: merging runs while the best pair's V^ratio > θ_merge, so a
# smaller θ merges more, and a real θ_merge = 0 would merge nearly every pair (every V^ratio is positive). The
# default is the category's θ_merge; a high θ_merge merges only pairs that overlap a lot, so it merges less than the
# default. Expected, for every shape: count without merging >= count at θ_merge 2.0 >= count at the default (the
# check below asserts both); θ_merge 2.0 merges almost nothing, since a ratio above 2 needs two nearly coinciding
# cuboids.

# %%
from fine2coarse.config import Config

counts = {}
for label, theta in (("no merging", 0), (f"θ_merge {Config().merge_threshold_for(CATEGORY)} (default)", None),
                     ("θ_merge 2.0", 2.0)):
    folder = work / f"cuboids_theta_{'default' if theta is None else theta}"
    fine2coarse("abstract", "--checkpoint", checkpoint, work / "dataset", "--out", folder, "--overwrite",
                "--no-progress", "--format", "json", *([] if theta is None else ["--merge-threshold", theta]))
    counts[label] = {p.stem: len(CuboidSet.load_json(p)) for p in sorted(folder.glob("*.json"))}
names = sorted(next(iter(counts.values())))
print(f"{'shape':10s} " + " ".join(f"{k:>22s}" for k in counts))
for n in names:
    print(f"{n:10s} " + " ".join(f"{c[n]:>22d}" for c in counts.values()))
base = counts["no merging"]
default = next(v for k, v in counts.items() if "default" in k)
most = max(names, key=lambda n: base[n] - default[n])
print(f"most merges at the default θ_merge: {most} ({base[most]} → {default[most]})")
assert all(default[n] <= base[n] for n in names), "merging never adds cuboids"
high = counts["θ_merge 2.0"]
assert all(default[n] <= high[n] <= base[n] for n in names), "a higher θ_merge merges less"

# %% [markdown]
# ## 3. How well do the cuboids fit the meshes?
#
# Sample points uniformly on each mesh (in its own frame) and measure the distance of each to the nearest cuboid
# *surface* (what the loss L_{X→P} measures) and to the nearest *solid* cuboid (0 when a point is inside one: the
# shape is covered there). Divided by the mesh's bounding-box diagonal, the numbers are comparable across meshes.

# %%
from fine2coarse.data.sampling import sample_surface

for p in sorted(src.glob("*.ply")):
    raw = load_mesh(p, labels=False)
    pts, _, _ = sample_surface(raw.vertices, raw.faces, SAMPLES, np.random.default_rng(0))
    cs = CuboidSet.load_json(work / "cuboids_yup" / f"{p.stem}.json")
    x = torch.as_tensor(pts, dtype=torch.float64)[None]
    r, t, s = cs.tensors(torch.float64)
    surface = point_cuboid_distance(x, r, t, s)[0].min(-1).values.numpy()
    solid = point_cuboid_distance(x, r, t, s, solid=True)[0].min(-1).values.numpy()
    diag = np.linalg.norm(np.ptp(raw.vertices, 0))
    print(f"{p.stem}: {len(cs):2d} cuboids; to the surfaces mean {surface.mean() / diag:.3f}, "
          f"95 % {np.quantile(surface, 0.95) / diag:.3f}; points outside every cuboid {100 * (solid > 0).mean():.0f} %,"
          f" their 95 % distance {np.quantile(solid, 0.95) / diag:.3f} (fractions of the diagonal)")

# %% [markdown]
# Read these numbers together with the number of cuboids. A network trained for only a few epochs (the fast mode
# without a shipped checkpoint) keeps all κ_max = 32 boxes: that many boxes near the surface can score small
# distances without being an abstraction at all. A trained network uses about κ_min cuboids that follow the parts,
# and its distances say how much detail that coarse abstraction gives up. Fit and compactness are the two sides the
# paper reports too (CD or IoU, and Num).
