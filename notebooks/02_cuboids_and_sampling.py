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
# # 02 · Cuboids and sampling: the primitives as differentiable tensors
#
# **What you will understand.** How fine2coarse stores a cuboid (a unit quaternion r, a translation t, half sizes s
# and an existence probability γ), how it moves points between the world and a cuboid's own frame, how it samples
# points on the surface and inside a cuboid so that gradients reach r, t and s, how it measures the exact distance
# from a point to a cuboid, and how the oriented bounding box of several cuboids (used by merging) is found.
#
# **What it builds on.** Notebook 01 (how many cuboids exist at each epoch). Here we look at a single cuboid set.
#
# **Paper.** Section *Cuboid Shape Abstraction*: the parameters p_m = [r_m, t_m, s_m, γ_m] of each cuboid; the
# reconstruction loss L_{P→X} = Σ_m (S_m / J) Σ_j Δ_j^m γ_m samples J points p_j^m on every cuboid (equations of
# the reconstruction loss, after Paschalidou et al.); *Merging primitives*: the oriented bounding box BB_ij and the
# volume ratio V_ij^ratio = (V(C_i) + V(C_j)) / V(BB_ij).
#
# Letters used in tensor shapes: **B** batch, **N** points, **M** cuboids, **J** samples per cuboid.
#
# **Runtime** (measured on 2 CPU cores shared with other work, one torch thread: `docs/results/course_times.json`):
# learner mode 8 to 15 s, fast mode (`F2C_FAST=1`) 9 to 15 s.

# %% tags=["parameters"]
import os

FAST = os.environ.get("F2C_FAST", "0") == "1"  # tests set F2C_FAST=1: fewer samples
J = 200 if FAST else 1000                        # samples per cuboid
GRID = 80 if FAST else 200                       # resolution of the distance images

# %%
import numpy as np
import torch

from fine2coarse import geometry as G
from fine2coarse import vis
from fine2coarse.cuboids import CuboidSet

_ = torch.manual_seed(0)

# %% [markdown]
# ## A cuboid set
#
# A `CuboidSet` holds one shape's cuboids as numpy arrays: `rotation` (M, 4) quaternions (w, x, y, z),
# `translation` (M, 3) centres, `half_size` (M, 3) half extents, `existence` (M,) γ, and `index` (M,), the
# *global* index m of the latent l_c^m the cuboid came from. Colours in every picture of the course come from the
# index, so the same latent always has the same colour. Here is a small table: a top and four slightly splayed legs.

# %%
axis_angle = vis.axis_angle  # quaternion (w, x, y, z) of a rotation by `degrees` about `axis`


# y is up (the course's frame, as in the data sets): the top at height y = 0.18, the legs along y, each
# tilted by 6° about the horizontal axis (sx, 0, sz) × y, so that its foot splays outwards.
legs = [(sx, sz) for sx in (-1, 1) for sz in (-1, 1)]
table = CuboidSet(
    rotation=[axis_angle([0, 1, 0], 0)] + [axis_angle([-sz, 0, sx], 6) for sx, sz in legs],
    translation=[[0, 0.18, 0]] + [[0.3 * sx, -0.05, 0.18 * sz] for sx, sz in legs],
    half_size=[[0.4, 0.03, 0.25]] + [[0.03, 0.2, 0.03]] * 4,
    existence=[1.0] * 5,
    index=[3, 17, 42, 64, 101],
)
print(len(table), "cuboids, indices", table.index.tolist())
vis.cuboid_plotter(table, labels=True, title="a table of 5 cuboids").show()

# %% [markdown]
# ## Frames: world = R(q)·local + t
#
# `quaternion_to_matrix` turns q into R(q); its **columns are the cuboid's axes** in world coordinates.
# `to_local(points, r, t)` gives every point in every cuboid's frame, R(q)ᵀ(x − t), shape (B, N, M, 3), and
# `to_world` maps back. The library works on batches, so a CuboidSet becomes tensors of shape (1, M, ·).

# %%
r, t, s = table.tensors()                       # (1, M, 4), (1, M, 3), (1, M, 3) float64
R = G.quaternion_to_matrix(r)                   # (1, M, 3, 3)
print("R of leg 1 is a rotation:", torch.allclose(R[0, 1] @ R[0, 1].T, torch.eye(3, dtype=R.dtype)),
      "det", float(torch.linalg.det(R[0, 1])))

x = torch.rand(1, 6, 3, dtype=torch.float64) - 0.5          # (B=1, N=6, 3) world points
local = G.to_local(x, r, t)                                  # (1, N, M, 3)
back = G.to_world(local.permute(0, 2, 1, 3), r, t)           # (1, M, N, 3): every cuboid maps them back
print("round trip error:", float((back - x[:, None]).abs().max()))

# %% [markdown]
# ## Corners, faces, area and volume
#
# In the local frame, corner k has coordinate +s_i on axis i when bit i of k is set; face f is normal to axis f // 2,
# on the − side for even f and the + side for odd f (the diagram is at the top of `fine2coarse/geometry.py`).
# Area and volume are 8(s_x s_y + s_y s_z + s_z s_x) and 8 s_x s_y s_z.

# %%
print("corners of the top (local signs):\n", G.CORNER_SIGNS.numpy().astype(int))
print("surface areas:", G.surface_area(s)[0].numpy().round(4))
print("volumes:      ", G.volume(s)[0].numpy().round(5))
mesh = table.to_trimesh()
print("as one mesh:", len(mesh.faces), "triangles; watertight per cuboid:",
      all(m.is_watertight for m in mesh.split(only_watertight=False)))

# %% [markdown]
# ## Sampling the surface and the volume
#
# The loss L_{P→X} compares J points p_j^m on every cuboid with the input points. `sample_surface(r, t, s, J)` picks
# a face in proportion to its area (stratified: each face gets its share of J up to one sample) and a uniform point on
# it; `sample_volume` takes s ⊙ U[−1, 1]³ in the local frame. Both build the point as R(q)(s ⊙ u) + t from random
# u that does not depend on the parameters (the reparameterisation trick), so **gradients reach r, t and s**.

# %%
surface, faces = G.sample_surface(r, t, s, J, return_faces=True)   # (1, M, J, 3), face ids (1, M, J)
inside = G.sample_volume(r, t, s, J)                               # (1, M, J, 3)

share = torch.stack([(faces[0, 0] == f).double().mean() for f in range(6)])
expected = G.face_areas(s)[0, 0] / G.surface_area(s)[0, 0]
print("table top, samples per face:", share.numpy().round(3))
print("             area share    :", expected.numpy().round(3))

vis.cuboid_plotter(table, points=surface.reshape(-1, 3), opacity=0.25, point_size=3,
                   title=f"{J} surface samples per cuboid").show()

# %%
local_s = G.to_local(surface[0].reshape(1, -1, 3), r, t)  # all samples in all frames
# A sample of cuboid m lies on its surface: max_i |local_i / s_i| = 1.
own = torch.stack([local_s[0, m * J:(m + 1) * J, m] for m in range(len(table))])  # (M, J, 3)
print("max |local / s| per cuboid (surface):", (own.abs() / s[0, :, None]).amax(-1).mean(-1).numpy().round(6))
print("all volume samples inside their cuboid:",
      bool(G.points_inside(inside[0].reshape(1, -1, 3), r, t, s)[0].reshape(len(table), J, -1)
           .diagonal(dim1=0, dim2=2).all()))

# %% [markdown]
# Gradients: move the samples of the table top towards a point above it and see which parameters want to change.

# %%
r_, t_, s_ = (a.clone().requires_grad_(True) for a in (r, t, s))
p = G.sample_surface(r_, t_, s_, J)[0, 0]                 # (J, 3) samples of the top
goal = torch.tensor([0.0, 0.5, 0.0], dtype=torch.float64)
loss = (p - goal).norm(dim=-1).mean()
loss.backward()
print("d loss / d t (top):", t_.grad[0, 0].numpy().round(3), "  d loss / d s (top):", s_.grad[0, 0].numpy().round(3))

# %% [markdown]
# The centre wants to move up (negative y gradient) and the top wants to shrink in x and z.
#
# ## Exact point-to-cuboid distances
#
# With q = |local| − s per axis, the distance to the **solid** cuboid is ‖max(q, 0)‖ (0 inside), and the distance to
# its **surface** adds max(−max_i q_i, 0) inside. `point_cuboid_distance(points, r, t, s, solid=False)` returns all
# (B, N, M) of them without any samples. Here is a slice z = 0 through one rotated cuboid.

# %%
rot = torch.tensor(axis_angle([0.3, 0.2, 1.0], 35))[None, None]
box = (rot, torch.zeros(1, 1, 3, dtype=torch.float64), torch.tensor([[[0.3, 0.15, 0.1]]], dtype=torch.float64))
u = np.linspace(-0.6, 0.6, GRID)
plane = torch.tensor(np.stack(np.meshgrid(u, u, [0.0], indexing="xy"), -1).reshape(1, -1, 3))
d_surface = G.point_cuboid_distance(plane, *box)[0, :, 0].reshape(GRID, GRID)
d_solid = G.point_cuboid_distance(plane, *box, solid=True)[0, :, 0].reshape(GRID, GRID)

fig = vis.new_figure(figsize=(9, 3.6))
for ax, d, name in zip(fig.subplots(1, 2), (d_surface, d_solid), ("surface (solid=False)", "solid (solid=True)")):
    im = ax.imshow(d.numpy(), extent=[-0.6, 0.6, -0.6, 0.6], origin="lower", cmap="magma")
    ax.contour(u, u, d.numpy(), levels=[0.02, 0.1, 0.2], colors="w", linewidths=0.6)
    ax.set_title(f"distance to the {name}")
    fig.colorbar(im, ax=ax, shrink=0.8)
fig

# %% [markdown]
# Gradients of the distances are finite everywhere, also at distance 0, so points on or inside cuboids never produce
# NaNs in training.

# %%
tt = box[1].clone().requires_grad_(True)
on_face = torch.tensor([[[0.0, 0.0, 0.1]]], dtype=torch.float64) @ G.quaternion_to_matrix(rot)[0, 0].T
d = G.point_cuboid_distance(on_face, box[0], tt, box[2], solid=True)
d.sum().backward()
print("distance of a point on a face:", d.item(), " gradient:", tt.grad.numpy().ravel())

# %% [markdown]
# ## Oriented bounding boxes: the first step of merging
#
# Merging (notebook 07) asks, for two cuboids C_i and C_j, how well one box BB_ij could replace them:
# V_ratio = (V(C_i) + V(C_j)) / V(BB_ij). `cuboids_bounding_box(r, t, s)` gives the oriented bounding box of each
# group of cuboids (B, G, ·) → (B, ·): the smallest of the boxes aligned with each cuboid's frame and with the
# principal axes of all corners.

# %%
def pair_ratio(i, j, cuboids=table):
    ri, ti, si = (a[:, [i, j]] for a in cuboids.tensors())
    bb_r, bb_t, bb_s = G.cuboids_bounding_box(ri, ti, si)
    ratio = G.volume(si).sum() / G.volume(bb_s)[0]
    return float(ratio), (bb_r, bb_t, bb_s)


for i, j in [(1, 2), (1, 3), (0, 1)]:
    print(f"cuboids {table.index[i]:>3} + {table.index[j]:>3}: V_ratio = {pair_ratio(i, j)[0]:.3f}")

# %% [markdown]
# Two legs far apart give a small ratio (a bad merge); a leg and the top too. Let us look at one bounding box and move
# a leg along x with a slider: the closer the legs, the higher the ratio. `vis.slider_panel` redraws a picture from
# a function of the slider values; the 3D view is rendered off screen to a PNG, so it works in every environment.

# %%
def two_legs(gap):
    legs2 = CuboidSet(
        rotation=[[1, 0, 0, 0]] * 2, translation=[[-gap / 2 - 0.03, 0, 0], [gap / 2 + 0.03, 0, 0]],
        half_size=[[0.03, 0.2, 0.03]] * 2, existence=[1, 1], index=[17, 42],
    )
    ratio, (bb_r, bb_t, bb_s) = pair_ratio(0, 1, legs2)
    pl = vis.cuboid_plotter(legs2, window_size=(480, 360), off_screen=True, title=f"gap {gap:.2f}: V_ratio = {ratio:.2f}")
    pl.add_mesh(G.to_pyvista(bb_r[0], bb_t[0], bb_s[0]), style="wireframe", color="black", line_width=2)
    return pl


gap_panel = vis.slider_panel(two_legs, gap=vis.float_slider("gap", 0.0, 0.6, 0.1, step=0.02))
gap_panel

# %% [markdown]
# ## Departures from the paper
#
# The paper gives a cuboid as p = [r, t, s, γ] and samples its surface "uniformly"; the rest of this lesson is
# the code's reading (its DECISION notes):
#
# - **Arrays**: "a CuboidSet is numpy (float64), because it is what the library passes around, writes and
#   compares; the geometry (geometry.py, merge.py, metrics.py, losses.py) is torch, because it is batched and
#   differentiated."
# - **The frame**: y up, front at +z, shapes "normalised to unit bounding-box diagonal and centred, so they fit in
#   [-0.5, 0.5]^3" (notebook 03); the paper does not say.
# - **Uniform surface samples** are stratified by face: each face gets its area share of J up to one sample.
# - **The box of a pair** here is `cuboids_bounding_box` (the cuboids' own frames and the PCA frame); merging
#   scores pairs with the *minimal* box instead (`geometry.minimal_bounding_box`, notebook 07), which the paper's
#   45° case needs.

# %% [markdown]
# ## Summary
#
# - A cuboid is p = [r, t, s, γ]: quaternion, centre, half sizes, existence; world = R(q)·local + t.
# - `sample_surface` and `sample_volume` draw J points per cuboid, area-proportional over the faces, and let
#   gradients flow back to r, t and s: that is what the reconstruction loss needs.
# - `point_cuboid_distance` is exact for the surface and the solid, in O(B·N·M) memory, with finite gradients.
# - `cuboids_bounding_box` boxes groups of cuboids; the volume ratio of a pair is what merging thresholds.
#
# ## Exercises
#
# 1. ★★ Estimate the volume of the table (the union of its cuboids; top and legs overlap) by Monte Carlo with
#    `points_inside`, and compare it with the sum of the cuboid volumes.
# 2. ★★ Outside a cuboid the distance field has unit gradient (‖∇_x d‖ = 1). Check it with autograd for random points
#    outside a rotated cuboid, and show that inside the *surface* distance also has unit gradient.
# 3. ★ Check the sampler: with J = 6000 samples on a cuboid with half sizes (0.4, 0.1, 0.05), compare the number of
#    samples per face with its area share, and the mean of the volume samples with the centre t.
#
# Solutions: `notebooks/solutions/02_cuboids_and_sampling_solutions.py`.
