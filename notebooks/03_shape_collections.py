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
# # 03 · Shape collections: procedural part-labelled shapes, real meshes, training samples
#
# **What you will understand.** Where the shapes that fine2coarse learns from come from: four procedural
# collections (chairs, tables, airplanes, humans) whose every triangle knows its part; how any mesh of your own is
# read, cleaned and normalised; and how a shape becomes the paper's training samples, the surface points X_S (with
# normals and part labels), the volume points X_V, and the 128³ occupancy the evaluation compares against. You will
# also see why the inside test is the *generalised winding number* and not ray parity.
#
# **What it builds on.** Notebook 02 sampled points on *cuboids*; here we sample the *shapes* the cuboids must fit.
#
# **Paper.** *Experimental Evaluation*: the collections (ShapeNet airplanes, chairs, tables and DFAUST humans,
# split 4:1 into train and test) and the co-segmentation parts (airplane: body, wing, tail, engine; chair: back,
# seat, leg, arm; table: top, support). *Cuboid Shape Abstraction*: the input point cloud X_S and the volume samples
# X_V of the losses L_surf and L_vol; the IoU on a 128³ grid. The unit-diagonal normalisation and the human part
# names (head, torso, arm, leg) are fine2coarse's, not the paper's (see "Departures from the paper" below).
#
# **Runtime** (measured on 2 CPU cores shared with other work, one torch thread: `docs/results/course_times.json`):
# learner mode 11 to 16 s, fast mode (`F2C_FAST=1`) 9 to 23 s.

# %% tags=["parameters"]
import os

FAST = os.environ.get("F2C_FAST", "0") == "1"  # tests set F2C_FAST=1: smaller collections and samples
PER_CATEGORY = 3 if FAST else 6                # shapes shown per category
MY_MESH = None                                 # a path to a mesh of your own (OBJ, OFF, PLY, STL, GLB, ...)
MY_UP = "z"                                    # its up axis ("y" or "z")

# %%
import tempfile
from collections import Counter
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pyvista as pv

from fine2coarse import grid
from fine2coarse.data import views
from fine2coarse.data.dataset import SAMPLES, PreparedDataset, ShapeDataset, make_loader, occupancy_of
from fine2coarse.data.generators import CATEGORIES, PART_NAMES, SUBTYPES, generate_shape
from fine2coarse.data.inside import winding_number
from fine2coarse.data.prepare import PrepareSettings, prepare

# %% [markdown]
# ## Four procedural collections
#
# `generate_shape(category, seed, index)` builds one shape from labelled solids (boxes, cylinders, capsules,
# ellipsoids, convex hulls) and unites them with manifold3d into **one watertight manifold**. manifold3d remembers
# which input solid every output triangle came from, so each face carries an exact part label. Part ids are fixed
# per category:

# %%
for cat in CATEGORIES:
    print(f"{cat:9s} parts: {', '.join(f'{k} {n}' for k, n in enumerate(PART_NAMES[cat])):38s} "
          f"sub-types: {', '.join(SUBTYPES[cat])}")

# %% [markdown]
# Every collection has **sub-types** that differ in structure, not only in proportions: chairs on four legs, on a
# pedestal with a star base, or on sled frames; tables on four legs, a pedestal or trestles; airliners, fighters and
# light aircraft; humans standing, in a T-pose, with raised arms, walking or sitting. Shape `index` has sub-type
# `SUBTYPES[cat][index % k]`, so a collection is balanced; all other choices (back style, arms, stretchers,
# engines, tail, joint angles, ...) are drawn from `numpy.random.default_rng([seed, index])`.
# Colours are part ids (tab10: 0 blue, 1 orange, 2 green, 3 red).

# %%
shapes = [generate_shape(cat, seed=0, index=i) for cat in CATEGORIES for i in range(PER_CATEGORY)]
views.collection_plotter(shapes, columns=PER_CATEGORY).show()

# %% [markdown]
# Each shape is closed, one piece, and fully labelled. trimesh confirms it (after merging the vertices, as any
# mesh reader would):

# %%
import trimesh

for s in shapes:
    m = trimesh.Trimesh(s.vertices, s.faces)
    parts = Counter(s.part_names[k] for k in s.face_labels)
    print(f"{s.category:9s} {s.subtype:10s} {len(s.faces):5d} faces, watertight {m.is_watertight}, "
          f"{len(m.split(only_watertight=False))} piece, faces per part {dict(parts)}")

# %% [markdown]
# To browse a collection interactively, pick a category and an index (the picture is rendered off screen, so this
# works everywhere):

# %%
from fine2coarse import vis


def one_shape(category, index):
    s = generate_shape(category, 0, index)
    pl = views.collection_plotter([s], columns=1, window_size=(520, 420), off_screen=True)
    return pl


browser = vis.slider_panel(one_shape, category=vis.dropdown("category", CATEGORIES, "chair"),
                           index=vis.int_slider("index", 0, 63, 0))
browser

# %% [markdown]
# ## The bundled samples: prepared datasets
#
# `data_samples/shapes` holds 40 shapes per category, prepared by `scripts/make_data_samples.py` (which runs
# `fine2coarse generate` and `fine2coarse prepare`). A prepared dataset is a folder with one compressed `.npz` per
# shape and a `manifest.csv`; the split is a fixed-seed 4:1 split per category, as in the paper.

# %%
ds = PreparedDataset(SAMPLES)
table = Counter((r["category"], r["split"]) for r in ds.records())
print({f"{c}/{s}": n for (c, s), n in sorted(table.items())})
print(Counter((r["category"], r["subtype"]) for r in ds.records(split="test")))

# %% [markdown]
# One record holds, in the **normalised frame** (bounding box centred at the origin, unit diagonal, so the shape
# lies in the evaluation cube [-0.5, 0.5]³):
#
# - `surface_points` X_S (P = 4096, 3), uniform over the surface area, with `surface_normals` and `surface_labels`;
# - `volume_points` X_V (Q = 4096, 3), uniform inside the shape;
# - `occupancy`: the 128³ grid of `fine2coarse.grid`, bit-packed, computed with the winding number;
# - `center`, `scale` (normalised = (original − center) / scale), `category`, `subtype`, `source`, `part_names`.

# %%
rec = ds.records(category="chair", split="test")[0]
arrays = ds.load(rec)
print({k: (v.shape, v.dtype) if hasattr(v, "shape") else v for k, v in arrays.items()})

pl = pv.Plotter(shape=(1, 2), window_size=[900, 420])
pl.subplot(0, 0)
views.points_plotter(arrays["surface_points"], arrays["surface_labels"], point_size=4, plotter=pl,
                     title="X_S coloured by part")
pl.subplot(0, 1)
views.points_plotter(arrays["volume_points"], color="darkorange", point_size=4, plotter=pl, title="X_V")
pl.show()

# %% [markdown]
# The occupancy is the ground truth of the IoU. Three slices through the grid ('ij' order over x, y, z):

# %%
occ = occupancy_of(arrays).reshape((grid.RESOLUTION,) * 3)
fig, axes = plt.subplots(1, 3, figsize=(10, 3.4))
mid = grid.RESOLUTION // 2
slices = [("x = 0 (y up, z right)", occ[mid]), ("y = 0 (x up, z right)", occ[:, mid]),
          ("z = 0 (y up, x right)", occ[:, :, mid].T)]
for ax, (name, img) in zip(axes, slices):
    ax.imshow(img, origin="lower", cmap="Greys")
    ax.set_title(name)
    ax.set_xticks([])
    ax.set_yticks([])
fig.suptitle(f"{rec['category']} ({rec['subtype']}): {occ.mean() * 100:.1f}% of the 128³ cells are inside")
plt.show()

# %% [markdown]
# ## Training batches
#
# `ShapeDataset` draws `num_points` of the P stored surface points and `num_volume_points` of the Q volume points
# per item: afresh every epoch in training mode (`set_epoch`), always the same subset in evaluation mode.

# %%
train = ShapeDataset(SAMPLES, split="train", category="airplane", num_points=1024, num_volume_points=512)
loader = make_loader(train, batch_size=8, seed=0)
batch = next(iter(loader))
print({k: tuple(v.shape) for k, v in batch.items()})
train.set_epoch(1)
print("epoch 1 draws other points:", not np.allclose(train[0]["surface_points"], batch["surface_points"][0]))

# %% [markdown]
# ## A mesh of your own
#
# Real meshes are messy: several pieces, holes, duplicated or flipped faces, arbitrary scale and placement, z up.
# `fine2coarse prepare` cleans them (merges duplicate vertices, drops degenerate and duplicated faces, makes the
# winding consistent), rotates the up axis to y, centres the bounding box and scales it to unit diagonal.
# Here is PyVista's bundled airplane (2,452 triangles in 8 pieces, not watertight, z up); set `MY_MESH` above to use
# your own file. On the command line: `fine2coarse prepare airplane.ply --out my_dataset --up z`.

# %%
work = Path(tempfile.mkdtemp())
if MY_MESH is None:
    from pyvista import examples

    mesh_path = work / "airplane.ply"
    examples.load_airplane().save(mesh_path)
else:
    mesh_path = Path(MY_MESH)
raw = trimesh.load(mesh_path, force="mesh")
print(f"{mesh_path.name}: {len(raw.faces)} faces, watertight {raw.is_watertight}, "
      f"{len(raw.split(only_watertight=False))} pieces, extents {np.round(raw.extents, 2)}")
summary = prepare(mesh_path, work / "dataset", PrepareSettings(up=MY_UP, volume_points=2048), progress=False)
print("\n".join(summary.lines()))

# %%
mine = PreparedDataset(work / "dataset")
if mine.records():
    a = mine.load(mine.records()[0])
    pl = pv.Plotter(shape=(1, 2), window_size=[900, 420])
    pl.subplot(0, 0)
    views.points_plotter(a["surface_points"], color="steelblue", point_size=3, plotter=pl,
                         title="X_S, normalised, y up")
    pl.subplot(0, 1)
    views.points_plotter(a["volume_points"], color="darkorange", point_size=3, plotter=pl, title="X_V")
    pl.show()
    print("normalised extents", np.round(np.ptp(a["surface_points"], 0), 3), "center", np.round(a["center"], 1),
          "scale", round(float(a["scale"]), 1))

# %% [markdown]
# ## Why the winding number
#
# The generalised winding number w(q) = Σ_f Ω_f(q) / 4π sums the solid angles of all triangles seen from q: 1 inside
# a closed surface, 0 outside, and in between near holes, where the surface closes itself with a "soap film" at
# w = ½. Ray parity (count crossings of a ray) flips wherever a ray escapes through a hole. Below: w on a slice
# through the airplane's fuselage, which is open; the w = ½ contour is the inside test.

# %%
from fine2coarse.data.io import load_mesh
from fine2coarse.data.normalize import apply_normalization, clean_mesh

r = load_mesh(mesh_path)
V, F, _ = clean_mesh(r.vertices, r.faces)
arr = mine.load(mine.records()[0]) if mine.records() else None
if arr is not None:
    Vn = apply_normalization(V, arr["center"], arr["scale"], arr["up_rotation"])
    n = 80 if FAST else 200
    xs = np.linspace(-0.5, 0.5, n)
    X, Y = np.meshgrid(xs, xs, indexing="xy")
    Q = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], 1)  # the plane z = 0
    w = winding_number(Vn, F, Q).reshape(n, n)
    fig, ax = plt.subplots(figsize=(5, 4.2))
    im = ax.imshow(w, origin="lower", extent=(-0.5, 0.5, -0.5, 0.5), cmap="RdBu_r", vmin=-0.2, vmax=1.2)
    ax.contour(X, Y, w, levels=[0.5], colors="k", linewidths=1)
    ax.set_xlabel("x")
    ax.set_ylabel("y (up)")
    fig.colorbar(im, label="winding number w")
    ax.set_title("w on the plane z = 0; black: w = 1/2")
    plt.show()

# %% [markdown]
# ## Departures from the paper
#
# What this lesson's data carry that the paper does not state (the DECISION notes of the code):
#
# - **Normalisation**: "shapes are normalised to unit bounding-box diagonal and centred, so they fit in
#   [-0.5, 0.5]^3" (`fine2coarse/model.py`), y up. The paper does not give its frame.
# - **Human part names**: the paper lists co-segmentation parts for planes, chairs and tables only; the humans'
#   head, torso, arm and leg are the procedural generator's labels.
# - **Procedural collections** stand in for ShapeNet and DFAUST (not bundled); "styles correlate with the
#   sub-type as in real collections", and every shape "is checked (watertight, one component, every declared part
#   present)".
# - **Inside test**: "|w| rather than w, so a mesh whose orientation is inverted everywhere is still" filled
#   (`data/inside.py`), and "the occupancy is precomputed" once per shape (`data/prepare.py`).
# - **Stored points**: "point coordinates are rounded to multiples of 2^-precision_bits (2^-14 = 6e-5 of the unit
#   diagonal)" (`data/prepare.py`).
# - **Part labels of `.seg` files**: ".seg files carry no part names, so label k becomes part id k - 1 named
#   'part_k'".

# %% [markdown]
# ## Summary
#
# - The procedural collections give part-labelled, watertight shapes with real sub-types, offline, in
#   milliseconds per shape; `fine2coarse generate` writes them as meshes plus a `.parts.json` label sidecar.
# - Any mesh (OBJ, OFF, PLY, STL, GLB/GLTF, folders, ShapeNet trees; `.pts` + `.seg` point clouds) is read, cleaned
#   and normalised: centred bounding box, unit diagonal, y up.
# - A prepared shape is X_S (with normals and labels), X_V, and the 128³ occupancy from the winding number, which
#   stays meaningful on meshes with holes.
# - `ShapeDataset` + `make_loader` feed the network, resampling every epoch.
#
# ## Exercises
#
# 1. ★★ Cut a hole into a box mesh (drop the two triangles of one face) and compare the inside test of
#    `fine2coarse.data.inside.inside` with ray parity (`trimesh.ray.ray_triangle.RayMeshIntersector(...).contains_points`)
#    on random points: which one still says "inside" for points in the box?
# 2. ★★ Are the sub-types of a collection visible without any learning? For 30 chairs, compute a 4×4×4 histogram of
#    X_S in the normalised cube and cluster with k-means (k = 3). Measure the purity of the clusters against the
#    sub-types.
# 3. ★★★ Write a generator for a three-legged stool with `fine2coarse.data.parts.Assembly` (a round seat and three
#    splayed legs that overlap it by a centimetre) and check that it is watertight, one piece, and labelled on every
#    face.
#
# Solutions: `notebooks/solutions/03_shape_collections_solutions.py`.
