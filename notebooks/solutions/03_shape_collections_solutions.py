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
# # 03 · Shape collections: solutions
#
# **Runtime** (measured on 2 CPU cores shared with other work, one torch thread: `docs/results/course_times.json`):
# learner mode 3 to 7 s, fast mode (`F2C_FAST=1`) 2 to 6 s.

# %% tags=["parameters"]
import os

FAST = os.environ.get("F2C_FAST", "0") == "1"
POINTS = 2000 if FAST else 20000  # random query points in exercise 1
CHAIRS = 15 if FAST else 30       # chairs clustered in exercise 2

# %%
import numpy as np
import trimesh

from fine2coarse.data.generators import SUBTYPES, generate_shape
from fine2coarse.data.inside import inside
from fine2coarse.data.normalize import normalize_vertices
from fine2coarse.data.sampling import sample_surface

# %% [markdown]
# ## 1. Winding number versus ray parity on a box with a hole
#
# We drop the two triangles of the box's +z face. Ray parity counts crossings along a ray: rays that leave through
# the hole cross the surface once fewer, so many points inside the box come out "outside" (and which ones depends
# on the ray direction). The winding number of a point inside stays above 1/2: the surface "closes" itself across
# the missing face, where w passes 1/2.

# %%
box = trimesh.creation.box((1.0, 1.0, 1.0))
normals = box.face_normals
open_box = trimesh.Trimesh(box.vertices, box.faces[normals[:, 2] < 0.5], process=False)
print("watertight:", open_box.is_watertight, "faces:", len(open_box.faces))

rng = np.random.default_rng(0)
Q = rng.uniform(-0.49, 0.49, (POINTS, 3))  # all inside the box
wn = inside(open_box.vertices, open_box.faces, Q)
parity = trimesh.ray.ray_triangle.RayMeshIntersector(open_box).contains_points(Q)
print(f"inside by winding number: {wn.mean() * 100:.1f}%   by ray parity: {parity.mean() * 100:.1f}%")
# along the axis through the hole: w = 5/6 at the centre (the hole subtends 1/6 of the sphere of directions),
# exactly 1/2 on the missing face, below 1/2 outside
from fine2coarse.data.inside import winding_number

z = np.array([0.0, 0.3, 0.45, 0.49, 0.5, 0.6, 1.0])
w = winding_number(open_box.vertices, open_box.faces, np.stack([0 * z, 0 * z, z], 1))
print("z:", z, "\nw:", np.round(w, 3))

# %% [markdown]
# ## 2. Sub-types without learning
#
# A coarse 4×4×4 histogram of the surface points is a crude shape descriptor. k-means with k = 3 on it, then the
# purity: the fraction of shapes whose cluster's majority sub-type is their own.

# %%
from sklearn.cluster import KMeans

feats, subtypes = [], []
for i in range(CHAIRS):
    s = generate_shape("chair", 0, i)
    V = normalize_vertices(s.vertices)[0]
    P, _, _ = sample_surface(V, s.faces, 3000, np.random.default_rng(i))
    h, _ = np.histogramdd(P, bins=4, range=[(-0.5, 0.5)] * 3)
    feats.append(h.ravel() / len(P))
    subtypes.append(s.subtype)
labels = KMeans(3, n_init=10, random_state=0).fit_predict(np.array(feats))
subtypes = np.array(subtypes)
purity = sum(max((subtypes[labels == c] == t).sum() for t in SUBTYPES["chair"]) for c in range(3)) / CHAIRS
print(f"k-means purity on {CHAIRS} chairs: {purity:.2f} (chance: about {1 / 3:.2f})")
for c in range(3):
    print(c, dict(zip(*np.unique(subtypes[labels == c], return_counts=True))))

# %% [markdown]
# ## 3. A three-legged stool
#
# Attachments overlap by a centimetre and never share a face plane (the union rule of `parts.py`): the legs run
# from the floor into the seat, and a splayed leg is a `beam` whose end faces stay horizontal.

# %%
from fine2coarse.data.parts import Assembly, beam, cylinder


def stool(rng):
    a = Assembly(("seat", "leg"))
    h, r, t = rng.uniform(0.45, 0.7), rng.uniform(0.15, 0.22), rng.uniform(0.03, 0.05)
    a.add("seat", cylinder((0, h, 0), (0, h + t, 0), r, segments=32))
    splay = rng.uniform(0.0, 0.08)
    for k in range(3):
        ang = 2 * np.pi * k / 3
        d = np.array([np.cos(ang), 0, np.sin(ang)])
        top = d * (r - 0.05) + [0, h + 0.01, 0]
        foot = d * (r - 0.05 + splay)
        a.add("leg", beam(foot, top, 0.03))
    return a.build(category="stool", subtype="three_legs")


for seed in range(3):
    s = stool(np.random.default_rng(seed))
    m = trimesh.Trimesh(s.vertices, s.faces)
    print(f"stool {seed}: watertight {m.is_watertight}, pieces {len(m.split(only_watertight=False))}, "
          f"labelled faces {np.all(s.face_labels >= 0)}, parts {sorted(set(s.face_labels.tolist()))}")
