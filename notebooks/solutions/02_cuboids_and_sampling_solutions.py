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
# # 02 · Cuboids and sampling: solutions
#
# **Runtime** (measured on 2 CPU cores shared with other work, one torch thread: `docs/results/course_times.json`):
# learner mode 3 to 6 s, fast mode (`F2C_FAST=1`) 3 to 6 s.

# %% tags=["parameters"]
import os

FAST = os.environ.get("F2C_FAST", "0") == "1"
SAMPLES = 20_000 if FAST else 400_000  # Monte-Carlo points for exercise 1

# %%
import numpy as np
import torch

from fine2coarse import geometry as G
from fine2coarse import vis
from fine2coarse.cuboids import CuboidSet

_ = torch.manual_seed(0)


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
r, t, s = table.tensors()

# %% [markdown]
# ## 1. Monte-Carlo volume of the table
#
# Sample uniformly in a box that holds every cuboid (the axis-aligned box of all corners) and count the points that
# lie in at least one cuboid.

# %%
c = G.corners(r, t, s).reshape(-1, 3)
lo, hi = c.min(0).values, c.max(0).values
x = lo + (hi - lo) * torch.rand(1, SAMPLES, 3, dtype=torch.float64)
hit = G.points_inside(x, r, t, s)[0].any(-1)              # (N,)
box_volume = float((hi - lo).prod())
union = box_volume * hit.double().mean().item()
stderr = box_volume * hit.double().std().item() / np.sqrt(SAMPLES)
total = G.volume(s).sum().item()
print(f"union ≈ {union:.5f} ± {stderr:.5f}, sum of cuboid volumes = {total:.5f}")

# %% [markdown]
# The union is smaller than the sum: the tops of the legs sit inside the table top. The overlap is what the sum
# counts twice.

# %% [markdown]
# ## 2. Unit gradient of the distance field

# %%
q = torch.tensor(axis_angle([1.0, -0.5, 0.3], 50))[None, None]
tc = torch.tensor([[[0.1, -0.05, 0.02]]], dtype=torch.float64)
sc = torch.tensor([[[0.3, 0.15, 0.1]]], dtype=torch.float64)
pts = (torch.rand(1, 400, 3, dtype=torch.float64) - 0.5) * 1.4
pts.requires_grad_(True)
d_solid = G.point_cuboid_distance(pts, q, tc, sc, solid=True)[0, :, 0]
(grad,) = torch.autograd.grad(d_solid.sum(), pts)
outside = d_solid.detach() > 1e-9
print("outside:", int(outside.sum()), "points, |grad| in", grad[0, outside].norm(dim=-1).aminmax())

d_surf = G.point_cuboid_distance(pts, q, tc, sc)[0, :, 0]
(grad_s,) = torch.autograd.grad(d_surf.sum(), pts)
inside = ~outside
print("inside: ", int(inside.sum()), "points, |grad| of the surface distance in", grad_s[0, inside].norm(dim=-1).aminmax())

# %% [markdown]
# ## 3. Checking the sampler

# %%
J = 6000
s3 = torch.tensor([[[0.4, 0.1, 0.05]]], dtype=torch.float64)
t3 = torch.tensor([[[0.2, -0.1, 0.3]]], dtype=torch.float64)
q3 = torch.tensor(axis_angle([0, 1, 1], 30))[None, None]
_, faces = G.sample_surface(q3, t3, s3, J, return_faces=True)
counts = torch.bincount(faces.reshape(-1), minlength=6).double()
expected = J * G.face_areas(s3)[0, 0] / G.surface_area(s3)[0, 0]
print("samples per face:", counts.numpy().astype(int))
print("J · area share  :", expected.numpy().round(1))
assert (counts - expected).abs().max() < 2  # stratified: within two samples of the area share

v = G.sample_volume(q3, t3, s3, J)[0, 0]
print("mean of volume samples:", v.mean(0).numpy().round(4), " centre:", t3[0, 0].numpy())
