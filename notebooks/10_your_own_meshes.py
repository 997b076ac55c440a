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
# # 10 · Your own meshes: prepare → train → abstract → export
#
# **What you will understand.** How to take a folder of your own mesh files through the whole tool: `prepare`
# (read, check, normalise and sample every file, skipping the bad ones with a reason), `train` (a short CPU run, or
# the shipped checkpoint of the category), `abstract` (predict, merge and write the cuboids as JSON and as OBJ, PLY
# and GLB meshes) and back to your meshes' own coordinates with `--frame original`.
#
# **What it builds on.** All of the course: 03 (what `prepare` writes), 05 and 06 (the network and its training),
# 07 (merging with θ_merge). Here we only drive the package, mostly through its command line.
#
# **Paper.** *Cuboid Shape Abstraction* (at inference only a surface point cloud X_S is needed), *Architecture
# Design*, *Merging primitives*, and *Hyper-Parameters* (the per-category κ_min and θ_merge).
#
# **Point it at your files.** Set `MY_MESHES` in the next cell to a folder of meshes (`.obj .ply .off .stl .glb
# .gltf`, searched recursively) and `CATEGORY` to what they are. With `MY_MESHES = None` the notebook writes a small
# demo folder itself: procedural chairs saved like a user's files (in millimetres, off-centre, several formats, no
# part labels), plus a broken and an empty file to show how bad input is reported. Everything is written under
# `WORK` (in `outputs/`), never into your folder or into `data_samples/`.
#
# **Runtime** (measured on 2 CPU cores shared with other work, one torch thread: `docs/results/course_times.json`):
# learner mode 109 to 198 s (69 to 126 s of it the 1000-step fine-tuning of section 8), fast mode (`F2C_FAST=1`)
# 23 to 32 s.

# %% tags=["parameters"]
import os

FAST = os.environ.get("F2C_FAST", "0") == "1"  # tests set F2C_FAST=1: a few shapes, a few epochs
MY_MESHES = None                                # a folder of your meshes; None: write a demo folder under WORK
CATEGORY = "chair"                              # what the shapes are: picks κ_min, θ_merge and the shipped checkpoint
UP = "y"                                        # up axis of your meshes: "y" or "z"
WORK = None                                     # None: outputs/10_your_own_meshes beside data_samples/
CHECKPOINTS = None                              # None: the shipped data_samples/checkpoints
TRAIN = None                                    # None: train only without a shipped checkpoint; True / False: always / never
EPOCHS = 3 if FAST else 150                     # epochs of a run here (3 learn nothing; the cpu preset's default is 500)
DEMO_SHAPES = 5 if FAST else 24                 # procedural shapes in the demo folder
SHOW = 3                                        # shapes shown as mesh beside cuboids

# %%
from fine2coarse import course  # every path through the package, whatever folder the kernel starts in

WORK = course.output(WORK, "10_your_own_meshes")
CHECKPOINTS = course.resolve(CHECKPOINTS, course.checkpoints_dir())

# %%
import csv
import json
import shlex
import time
from pathlib import Path

import numpy as np
import pyvista as pv
import trimesh
from IPython.display import HTML, display

from fine2coarse import vis
from fine2coarse.cli import main as fine2coarse_main
from fine2coarse.cuboids import CuboidSet

work = Path(WORK)
work.mkdir(parents=True, exist_ok=True)


def fine2coarse(*args):
    """Run `fine2coarse ARGS` in this kernel, exactly as the command line would (prints the command first).
    Raises RuntimeError when the command fails, so that a failed step stops the notebook."""
    argv = [str(a) for a in args]
    print("$ fine2coarse " + " ".join(shlex.quote(a) for a in argv))
    start = time.perf_counter()
    rc = fine2coarse_main(argv)
    print(f"(exit status {rc}, {time.perf_counter() - start:.1f} s)")
    if rc != 0:
        raise RuntimeError(f"fine2coarse {argv[0]} failed with exit status {rc}: see its messages above")

# %% [markdown]
# ## 0. The folder of meshes
#
# Your own files usually come without part labels, in some unit, somewhere in space. The demo folder imitates
# that: procedural shapes from `fine2coarse.data.generators` (what `fine2coarse generate` writes, minus its part
# label sidecars), scaled to millimetres, moved off the origin and saved as PLY, OBJ, OFF, STL and GLB. Two files
# are bad on purpose: `broken.obj` holds text that is not a mesh, `empty.stl` holds nothing. A `README.txt` is not a
# mesh at all and is ignored.

# %%
def write_demo_folder(folder, category, count):
    from fine2coarse.data.export import write_mesh
    from fine2coarse.data.generators import generate_shape

    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    formats = ("ply", "obj", "off", "stl", "glb")
    for i in range(count):
        shape = generate_shape(category, seed=7, index=i)
        vertices = shape.vertices * 1000.0 + rng.uniform(-500, 500, 3)  # millimetres, off-centre
        if UP == "z":  # the demo's generator is +y up; turn it so that +z is up
            vertices = vertices[:, [0, 2, 1]] * [1, -1, 1]
        write_mesh(folder / f"{category}_{i:02d}.{formats[i % len(formats)]}", vertices, shape.faces)
    (folder / "broken.obj").write_text("this is not a mesh\nv 1 2\nf 1 2 3\n")
    (folder / "empty.stl").write_bytes(b"")
    (folder / "README.txt").write_text("demo meshes written by notebooks/10_your_own_meshes\n")


if MY_MESHES is None:
    src = work / "demo_meshes"
    write_demo_folder(src, CATEGORY, DEMO_SHAPES)
else:
    src = Path(MY_MESHES).expanduser()
    if not src.is_dir():
        raise FileNotFoundError(f"MY_MESHES = {MY_MESHES!r}: no such folder")
out = work / f"{src.name}_f2c"  # dataset/, run/, cuboids/, cuboids_original/ of this folder
files = sorted(p for p in src.rglob("*") if p.is_file())
print(f"{src}: {len(files)} files")
for p in files[:12]:
    print(f"  {p.relative_to(src)}  ({p.stat().st_size:,} bytes)")
if len(files) > 12:
    print(f"  ... and {len(files) - 12} more")

# %% [markdown]
# ## 1. Prepare: a dataset folder with a manifest
#
# `fine2coarse prepare` reads every mesh, cleans it, normalises it to a unit bounding-box diagonal around the origin
# (normalised = (original − center) / scale, with +y up; `--up z` turns z-up meshes), samples surface points with
# normals and points inside, and writes one `.npz` per shape and a `manifest.csv`. A file that cannot be used is
# **skipped with a one-line reason**, and the others go on. A rerun resumes: finished shapes are not redone.
#
# DECISION: we prepare with `--no-occupancy`. The 128³ occupancy grid is only needed to *evaluate* IoU and costs
# about a second per shape; without it the normalised mesh is stored, and evaluation computes the grid when asked.

# %%
dataset = out / "dataset"
fine2coarse("prepare", src, "--out", dataset, "--category", CATEGORY, "--up", UP, "--no-occupancy",
            *(["--quiet"] if FAST else []))

# %%
with open(dataset / "manifest.csv", newline="") as f:
    manifest = list(csv.DictReader(f))
columns = ["source", "status", "reason", "split", "file", "num_faces"]
rows = "".join("<tr>" + "".join(f"<td>{r[c]}</td>" for c in columns) + "</tr>" for r in manifest)
display(HTML(f"<table><tr>{''.join(f'<th>{c}</th>' for c in columns)}</tr>{rows}</table>"))
skipped = [r for r in manifest if r["status"] != "ok"]
print(f"{len(manifest) - len(skipped)} shapes ok "
      f"({sum(r['split'] == 'train' for r in manifest)} train, {sum(r['split'] == 'test' for r in manifest)} test), "
      f"{len(skipped)} skipped")

# %% [markdown]
# The split is a fixed-seed 4:1 train/test split per category (the paper's ratio), so the test shapes are ones the
# network did not train on.
#
# ## 2. A network: the shipped checkpoint, or a short training run
#
# The course ships one checkpoint per category, pre-trained with the `cpu` preset on the procedural variety corpus
# (512 generated shapes per category, 10000 steps = 78 epochs from fine to coarse, then 20000 more steps held at
# κ_min; `scripts/make_checkpoints.py`, notebook 06), not on your meshes.
# It knows chairs like the generated chairs, which vary more than the bundled ones; your chairs may still differ, and
# then a network trained on *your* folder (or the checkpoint fine-tuned on it, section 8) does better.
# `fine2coarse train --config cpu` trains one on the CPU (the `cpu` preset: 4000 steps, whatever the number of
# shapes; the shipped checkpoints logged 2198.9 to 2622.8 s on one thread for their 29952 steps,
# `data_samples/checkpoints/*.log.jsonl`, so 4000 steps take five to six minutes on a free core, and `train` prints
# its own estimate before the first step). In the fast mode of the tests it runs 3 epochs, which only shows the
# mechanics: such a network has learnt nothing yet.

# %%
from fine2coarse.checkpoints import read_checkpoint

shipped = Path(CHECKPOINTS) / f"{CATEGORY}.pt"
run = out / "run"
train_now = (not shipped.is_file()) if TRAIN is None else bool(TRAIN)
if train_now:
    done = run / "checkpoint.pt"
    previous = read_checkpoint(done) if done.is_file() else None
    if previous is not None and previous["epoch"] == previous["config"]["epochs"] == EPOCHS:
        print(f"{done}: already trained for {EPOCHS} epochs; using it (delete {run} to train again)")
    else:
        fine2coarse("train", "--config", "cpu", "--data", dataset, "--out", run, "--category", CATEGORY,
                    "--set", f"epochs={EPOCHS}", *(["--no-progress"] if FAST else []))
    checkpoint = done
else:
    if not shipped.is_file():
        raise FileNotFoundError(f"TRAIN = False but there is no shipped checkpoint {shipped} (make checkpoints)")
    checkpoint = shipped
    print(f"using the shipped checkpoint {checkpoint}")

# %%
if train_now:
    from fine2coarse.train import read_log

    log = read_log(run)
    fig = vis.new_figure(figsize=(9.0, 3.0))
    ax1, ax2 = fig.subplots(1, 2)
    epochs = [r["epoch"] for r in log]
    ax1.plot(epochs, [r["loss"] for r in log], "o-")
    ax1.set_xlabel("epoch")
    ax1.set_ylabel("loss")
    ax1.set_yscale("log")
    ax2.plot(epochs, [r["target_count"] for r in log], label="Γ(φ) target count")
    ax2.plot(epochs, [r["mean_cuboids"] for r in log], "o-", label="mean cuboids with γ > 0.5")
    ax2.plot(epochs, [r["active_latents"] for r in log], "--", label="active latents")
    ax2.set_xlabel("epoch")
    ax2.legend(fontsize=8)
    for ax in (ax1, ax2):
        ax.xaxis.get_major_locator().set_params(integer=True)
    fig.suptitle(f"training on {src.name}: {len(log)} epochs, {sum(r['seconds'] for r in log):.1f} s")
    display(fig)

# %% [markdown]
# ## 3. Abstract and export
#
# `fine2coarse abstract` predicts the cuboids of every shape, keeps those with γ > 0.5, discards the surplus cuboids
# that cover < 1 % of the surface (07; `--keep-surplus` keeps them), merges the rest with the category's θ_merge (07)
# (`--refine` fits them to each shape first, 08) and writes per shape `NAME.json` (the abstraction) and `NAME.obj / .ply / .glb`
# (the cuboids as one mesh, coloured by their global index m, for any 3D viewer). It skips shapes whose JSON
# exists (resume); we pass `--overwrite` because the checkpoint may have changed since the last run.
#
# First on the **prepared dataset**: the cuboids come out in the normalised frame of each shape.

# %%
cuboids_dir = out / "cuboids"
fine2coarse("abstract", "--checkpoint", checkpoint, dataset, "--out", cuboids_dir, "--format", "json,obj,ply,glb",
            "--overwrite", *(["--no-progress"] if FAST else []))

# %% [markdown]
# Then on the **mesh folder itself** with `--frame original`: `abstract` reads, normalises and samples each file on
# the fly and writes the cuboids back in the file's own coordinates (here millimetres, off-centre). The bad files
# are skipped with their reason here too.
#
# A mesh file read directly is taken as +y up. For z-up meshes (`UP = "z"`) we abstract the prepared dataset with
# `--frame original` instead: the dataset remembers the up rotation, and the cuboids are turned back with it.

# %%
original_dir = out / "cuboids_original"
fine2coarse("abstract", "--checkpoint", checkpoint, src if UP == "y" else dataset, "--out", original_dir,
            "--format", "json,glb", "--frame", "original", "--overwrite", *(["--no-progress"] if FAST else []))

# %% [markdown]
# ## 4. The cuboid JSON
#
# One object per shape: `cuboids` (rotation as a unit quaternion (w, x, y, z), translation = the centre, half_size =
# half the edge lengths along the cuboid's own axes, existence γ, the global latent `index` m and the `ancestors`
# bit mask of the predicted cuboids merged into it), `normalization` (center and scale of the frame the cuboids are
# in), the θ_merge used and the checkpoint. Here is one, with only its first cuboid shown:

# %%
names = sorted(p.stem for p in cuboids_dir.glob("*.json"))
first = json.loads((cuboids_dir / f"{names[0]}.json").read_text())
print(f"{len(names)} abstractions in {cuboids_dir}; {names[0]}.json has {len(first['cuboids'])} cuboids:\n")
for key, value in first.items():
    if key == "cuboids":
        print(' "cuboids": [' + json.dumps(value[0]) + (f", ... {len(value) - 1} more" if len(value) > 1 else "") + "]")
    else:
        print(f" {json.dumps(key)}: {json.dumps(value)}")

# %%
for name in names:
    cs = CuboidSet.load_json(cuboids_dir / f"{name}.json")
    predicted = sum(bin(a).count("1") for a in cs.ancestors)  # the cuboids with γ > 0.5 before merging
    shown_index = str(cs.index.tolist()) if len(cs) <= 12 else str(cs.index[:10].tolist())[:-1] + ", ...]"
    merges = predicted - len(cs)
    print(f"{name:14s} {len(cs):2d} cuboids from {predicted:2d} predicted ({merges} merge{'' if merges == 1 else 's'}); "
          f"indices m {shown_index}")

# %% [markdown]
# Reading it back in Python is one line (`CuboidSet.load_json`), and so is going to the original frame
# (`in_original_frame()`: original = normalised · scale + center). For our demo the JSON written with
# `--frame original` must hold the same cuboids:

# %%
name = names[0]
normalised = CuboidSet.load_json(cuboids_dir / f"{name}.json")
original = CuboidSet.load_json(original_dir / f"{name}.json")
print(f"{name}: center {np.round(normalised.center, 1)}, scale {normalised.scale:.1f}")
common = sorted(set(normalised.index.tolist()) & set(original.index.tolist()))
back = normalised.in_original_frame()
a = back.translation[[normalised.index.tolist().index(m) for m in common]]
b = original.translation[[original.index.tolist().index(m) for m in common]]
print(f"{len(normalised)} and {len(original)} cuboids; on the {len(common)} latents both have, the centres differ by"
      f" at most {np.abs(a - b).max():.3g} (in the file's units; the shape's diagonal is {normalised.scale:.0f})")

# %% [markdown]
# The two routes see the same points: `abstract` on a mesh runs `prepare`'s cleaning, normalisation and seeded
# sampling (`fine2coarse/inputs.py`), so the cuboids are the same and only the frame differs (any difference
# left is float rounding of the frame change). The seed of a shape's samples comes from its name relative to the
# folder you give, so give both commands the same folder.
#
# ## 5. Mesh beside cuboids, in the mesh's own frame
#
# Top: your mesh as read from the file. Bottom: the cuboids of `cuboids_original/NAME.json`, in the same
# coordinates and the same camera.

# %%
def mesh_of(path):
    from fine2coarse.data.io import load_mesh

    raw = load_mesh(path, labels=False)
    return pv.wrap(trimesh.Trimesh(raw.vertices, raw.faces, process=False))


sources = {str(Path(r["source"]).with_suffix("")): src / r["source"] for r in manifest if r["status"] == "ok"}
shown = [n for n in names if (original_dir / f"{n}.json").is_file()][:SHOW]
pl = pv.Plotter(shape=(2, len(shown)), window_size=(330 * len(shown), 600), off_screen=pv.OFF_SCREEN)
for k, n in enumerate(shown):
    cs = CuboidSet.load_json(original_dir / f"{n}.json")
    pl.subplot(0, k)
    pl.add_mesh(mesh_of(sources[n]), color="#c8c8c8", show_edges=False)
    pl.add_text(f"{sources[n].name}", font_size=9)
    vis.y_up(pl, up=UP)  # the one camera, turned with the file's up axis
    pl.subplot(1, k)
    pl.add_mesh(mesh_of(sources[n]), color="#c8c8c8")
    vis.cuboid_plotter(cs, plotter=pl, opacity=0.55, title=f"{len(cs)} cuboids over the mesh")
    vis.y_up(pl, up=UP)
    pl.link_views([len(shown) + k, k])  # mesh and cuboids of one shape share the camera framing both
pl.show()

# %% [markdown]
# A quick numerical check that the frames line up: the box around all cuboid corners against the bounding box of
# the mesh, in the file's units.

# %%
from fine2coarse.geometry import corners

for n in shown:
    cs = CuboidSet.load_json(original_dir / f"{n}.json")
    c = corners(*cs.tensors()).reshape(-1, 3).numpy()
    mesh_lo, mesh_hi = mesh_of(sources[n]).bounds[::2], mesh_of(sources[n]).bounds[1::2]
    print(f"{n:12s} mesh  {np.round(mesh_lo)} .. {np.round(mesh_hi)}\n{'':12s} boxes {np.round(c.min(0))} .. {np.round(c.max(0))}")

# %% [markdown]
# ## 6. Where the files are

# %%
def tree(folder, limit=8):
    for sub in sorted(p for p in folder.iterdir() if p.is_dir()):
        files = sorted(p for p in sub.rglob("*") if p.is_file())
        size = sum(p.stat().st_size for p in files)
        print(f"{sub}/  ({len(files)} files, {size / 1e6:.2f} MB)")
        for p in files[:limit]:
            print(f"    {p.relative_to(sub)}  {p.stat().st_size:,} bytes")
        if len(files) > limit:
            print(f"    ... {len(files) - limit} more")


tree(out)

# %% [markdown]
# The meshes are ordinary files any viewer opens (GLB keeps the per-cuboid colours). Each cuboid is 12 triangles:

# %%
glb = trimesh.load(cuboids_dir / f"{names[0]}.glb")
triangles = sum(len(g.faces) for g in glb.dump()) if isinstance(glb, trimesh.Scene) else len(glb.faces)
print(f"{names[0]}.glb: {triangles} triangles = 12 × {triangles // 12} cuboids; "
      f"the JSON has {len(CuboidSet.load_json(cuboids_dir / f'{names[0]}.json'))}")

# %% [markdown]
# ## 7. Real furniture: the network, then refinement
#
# Procedural chairs (the variety corpus) are what the shipped checkpoint was trained on. Real furniture is thinner,
# rounder and more varied: `data_samples/real` holds 27 chairs (with benches, stools and couches) and 20 tables
# from two CC0 furniture kits, prepared like any folder of yours (`data_samples/real/LICENSE.md`). Abstracted as the network predicts
# them, and then with `--refine`: the kept cuboids are fitted to each shape with the training losses (L_surf + L_vol),
# keeping each cuboid's index, and a cuboid that covers nothing on its own is re-seated on an uncovered part or
# removed, and one that fits its points loosely is split (`fine2coarse/refine.py`, a step beyond the paper; a
# re-seated or added cuboid gets a fresh index). The network's cuboids do follow
# each shape's big parts (a long seat box and a long back for the couch and the bench, a seat and a back for the desk
# chair), but its leg cuboids are short bars and specks that float under or beside the seat, away from the real legs.
# Watch how much of the fit refinement recovers (the cell prints each shape's CD before and after). Notebook 11
# shows why the gradient steps alone cannot move a floating bar onto a leg, and how the re-seating does.

# %%
real = course.samples_dir() / "real"
real_cat = CATEGORY if CATEGORY in ("chair", "table") else "chair"
for steps, folder in ((0, work / "real_network"), (50 if FAST else 200, work / "real_refined")):
    fine2coarse("abstract", real, "--checkpoint", CHECKPOINTS / f"{real_cat}.pt", "--out", folder, "--split", "test",
                "--category", real_cat, "--format", "json", "--refine", steps, "--no-progress")

from fine2coarse.checkpoints import load_model
from fine2coarse.data.dataset import PreparedDataset
from fine2coarse.demo import side_by_side_png
from fine2coarse.metrics import cuboid_chamfer

kappa_max = load_model(CHECKPOINTS / f"{real_cat}.pt")[1].kappa_max  # indices from κ_max on: cuboids a move placed
real_ds = PreparedDataset(real)
items, cds = [], []
for rec in real_ds.records("test", real_cat)[:SHOW]:
    arrays, name = real_ds.load(rec), str(Path(rec["file"]).with_suffix(""))
    raw = CuboidSet.load_json(work / "real_network" / f"{name}.json")
    refined = CuboidSet.load_json(work / "real_refined" / f"{name}.json")
    # refinement keeps the network's cuboids' indices (a spare one may go, a re-seated or added one gets a fresh one)
    assert {i for i in refined.index.tolist() if i < kappa_max} <= set(raw.index.tolist())
    cds.append((cuboid_chamfer(raw, arrays["surface_points"]), cuboid_chamfer(refined, arrays["surface_points"])))
    items.append((Path(rec["source"]).stem, arrays, None, [("network: ", raw), ("refined: ", refined)]))
for (title, *_), (a, b) in zip(items, cds):
    print(f"{title:28s} CD network {a:.4f} -> refined {b:.4f}")
from IPython.display import Image

display(Image(filename=str(side_by_side_png(items, work / "real_furniture.png", tile=(260, 260)))))

# %% [markdown]
# **Browse them.** Every real test shape, as the network predicted it or refined: pick a shape and switch between the
# two, and read under the view what refinement changed (CD, F-score, stray cuboids, uncovered surface: notebook 11
# explains the last three). Under `make lab` the view is live and keeps your camera while you switch.

# %%
from fine2coarse.metrics import structure_metrics

real_shapes = {str(Path(rec["file"]).with_suffix("")): real_ds.load(rec) for rec in real_ds.records("test", real_cat)}


def draw_real(plotter, name, version):
    arrays = real_shapes[name]
    cs = CuboidSet.load_json(work / ("real_network" if version == "network" else "real_refined") / f"{name}.json")
    vis.cuboid_plotter(cs, points=arrays["surface_points"][::2], point_size=2, plotter=plotter, opacity=0.8)
    m = structure_metrics(cs, arrays["surface_points"])
    return (f"{name}, {version}: {len(cs)} cuboids, CD {cuboid_chamfer(cs, arrays['surface_points']):.4f}, "
            f"F-score {m['fscore']:.3f}, {m['stray']} stray, {100 * m['uncovered']:.1f} % of the surface uncovered")


real_view = vis.live_scene(draw_real, name=vis.dropdown("shape", sorted(real_shapes)),
                           version=vis.dropdown("cuboids", ["network", "refined"]), window_size=(520, 420),
                           title=f"real {real_cat}s of data_samples/real, test split")
real_view

# %%
# The same from code, on a second, hidden copy: switching to the refined cuboids changes the picture and the numbers.
probe = vis.live_scene(draw_real, name=vis.dropdown("shape", sorted(real_shapes)),
                       version=vis.dropdown("cuboids", ["network", "refined"]), live=False)
network_png, network_text = probe.pngs[0], probe.text
probe.set(version="refined")
assert probe.pngs[0] != network_png and probe.text != network_text
print(network_text, "\n" + probe.text)

# %% [markdown]
# ## 8. Adapting the checkpoint to your collection: fine-tuning
#
# Refinement fits each shape on its own; fine-tuning teaches the *network* your collection.
# `fine2coarse train --init CKPT` starts from a checkpoint's weights and latents (so each cuboid index keeps its
# meaning and the co-segmentation of notebook 09 still lines up) and trains on your prepared folder. The checkpoint has
# already gone from fine to coarse, so the schedule is held at κ_min (`schedule=constant`, as in the second stage of
# every shipped checkpoint) and a short run does: 1000 steps (the cell below, with its two evaluations, took 69 to
# 126 s on the shared 2-core machine of `docs/results/course_times.json`; `docs/results.md` compares it with
# training from scratch on real development meshes). Here: the real training chairs (or tables) of
# `data_samples/real`, then its test shapes scored before and after (notebook 08's table, no baselines). Fine-tuning
# never hands back something worse than it started from: `train --init` holds out a fifth of the training shapes
# (seeded, listed in `RUN/holdout.json`), scores the start and every 250 steps on them, keeps the best of these in
# `RUN/checkpoint.pt` and prints what it kept and why (`--holdout 0` trains on every shape). On the 5
# real test chairs 1000 steps took IoU from 63.3 to 71.2 % and CD from 0.0251 to 0.0207
# (`docs/results/real_fine_tune.json`, measured again by `make results`).

# %%
from fine2coarse.evaluate import evaluate

FT_STEPS = 20 if FAST else 1000  # 20 steps in the tests' fast mode: the mechanics only
ft_run = work / "fine_tuned"
fine2coarse("train", "--config", "cpu", "--init", CHECKPOINTS / f"{real_cat}.pt", "--data", real, "--out", ft_run,
            "--category", real_cat, "--overwrite", "--set", "schedule=constant", f"steps={FT_STEPS}", "warmup_steps=10",
            *(["--no-progress"] if FAST else []))
for label, ckpt in (("shipped", CHECKPOINTS / f"{real_cat}.pt"), (f"fine-tuned {FT_STEPS} steps", ft_run / "checkpoint.pt")):
    scored, _ = evaluate([ckpt], real, split="test", with_baselines=False, categories=[real_cat], progress=False)
    row = scored[real_cat]["f2c"]
    print(f"{label:24s} {real_cat} test: Num {row['num']:.2f}  CD {row['cd']:.4f}  IoU {100 * row['iou']:.1f} %")

# %% [markdown]
# ## Departures from the paper
#
# The paper trains and evaluates on ShapeNet and DFAUST; driving the method on your own files needs readings it
# does not give (the DECISION notes of `fine2coarse/data/prepare.py`, `inputs.py`, `abstraction.py`, `refine.py`
# and `train.py`):
#
# - **Normalisation**: every mesh is centred on its bounding box and scaled to unit bounding-box diagonal, +y up
#   (03); `--frame original` turns the cuboids back.
# - **The occupancy grid**: "the occupancy is precomputed" by `prepare` for IoU; `--no-occupancy` skips it, and
#   evaluation computes it when asked. X_V of a mesh read directly "is drawn from candidates uniform in its bounding
#   box, not from prepare's occupancy-guided ones: the same distribution (uniform inside, the same inside test)".
# - **Surplus cuboids**: "a kept cuboid is surplus below the 1 % of the surface points" it is nearest to, and is
#   dropped before merging (07; `--keep-surplus` keeps the paper's C).
# - **Refinement** (`--refine`, beyond the paper): the kept cuboids are fitted to each shape with L_surf + L_vol,
#   γ held at 1, then the structure moves re-seat, add, split and remove cuboids (11).
# - **Fine-tuning** (`train --init`, beyond the paper): Γ held at κ_min, a fifth of the training shapes held out,
#   and "the score is the hold-out IoU of the merged cuboids": the best of the start and the checks is kept.

# %% [markdown]
# ## Summary
#
# - `fine2coarse prepare FOLDER --out DATASET --category C` turns any folder of meshes into a dataset; bad files
#   are skipped with a reason in `manifest.csv`, and reruns resume.
# - `fine2coarse train --config cpu --data DATASET --out RUN` trains a network on the CPU; the shipped checkpoint
#   of the category is the quick alternative.
# - `fine2coarse abstract --checkpoint CKPT INPUT --out OUT --format json,obj,ply,glb` writes the merged
#   abstraction of every shape: the JSON is the abstraction, the meshes are for viewing; `--frame original` puts it
#   back in the input's own coordinates.
# - Everything is in `WORK`: `dataset/`, `run/`, `cuboids/` (normalised frame) and `cuboids_original/`.
# - On real furniture `--refine` fits the network's cuboids to each shape and keeps their indices (section 7);
#   `train --init CKPT --set schedule=constant steps=1000` adapts the network itself to your collection in about a
#   minute (section 8).
#
# ## Exercises
#
# 1. **★★ A z-up folder.** Write a copy of the demo meshes with +z up (swap y and z), prepare it with `--up z`, abstract
#    it with `--frame original` and check that the cuboids still line up with the meshes.
# 2. **★ How many cuboids?** Abstract the dataset without merging, with the category's θ_merge, and with a high
#    θ_merge, and compare the number of cuboids per shape. Which shapes merge most? (Careful: on the command line
#    `--merge-threshold 0` is a switch, "0 or less: no merging". It is *not* θ_merge = 0: by the rule of notebook 07,
#    merge while V^ratio > θ_merge, a smaller θ merges *more*, and θ = 0 would merge nearly every pair.)
# 3. **★★ How well do the cuboids fit your meshes?** In the original frame, sample points on each mesh and compute their
#    distance to the nearest cuboid (`geometry.point_cuboid_distance`); report the mean and the 95th percentile as a
#    fraction of the mesh's diagonal.
#
# Solutions: `notebooks/solutions/10_your_own_meshes_solutions.py`.
