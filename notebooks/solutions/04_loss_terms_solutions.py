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
# # 04 · The loss terms — solutions

# %% tags=["parameters"]
import os

FAST = os.environ.get("F2C_FAST", "0") == "1"
DATA = "../../data_samples/shapes"
CATEGORY = "chair"

# %%
from pathlib import Path

import numpy as np
import torch

from fine2coarse import geometry, losses

if (Path(DATA) / "manifest.csv").is_file():
    from fine2coarse.data.dataset import ShapeDataset

    ds = ShapeDataset(DATA, split="test", num_points=2048, num_volume_points=2048, train=False, category=CATEGORY)
    XS, XV = ds[0]["surface_points"][None].double(), ds[0]["volume_points"][None].double()
else:  # a single box stands in for the bundled shapes
    q = torch.tensor([[[1.0, 0, 0, 0]]], dtype=torch.float64)
    t0, s0 = torch.zeros(1, 1, 3, dtype=torch.float64), torch.full((1, 1, 3), 0.2, dtype=torch.float64)
    XS = geometry.sample_surface(q, t0, s0, 2048)[0]
    XV = geometry.sample_volume(q, t0, s0, 2048)[0]
q1 = torch.tensor([[[1.0, 0, 0, 0]]], dtype=torch.float64)


def terms(t, s, alpha, beta, size_mode="normalized", J=512):
    t = torch.as_tensor(t, dtype=torch.float64).reshape(1, 1, 3)
    s = torch.as_tensor(s, dtype=torch.float64).reshape(1, 1, 3)
    g, gens = torch.ones(1, 1, dtype=torch.float64), [torch.Generator().manual_seed(0)]
    surf = losses.reconstruction_term("surf", q1, t, s, g, XS, J, alpha, beta, "analytic", size_mode, gens)
    vol = losses.reconstruction_term("vol", q1, t, s, g, XV, J, alpha, beta, "analytic", size_mode, gens)
    return surf, vol


lo, hi = XS[0].min(0).values, XS[0].max(0).values
centre, half = (lo + hi) / 2, (hi - lo) / 2

# %% [markdown]
# ## 1. α = β = 1 while the cuboid grows past the shape
#
# Growing the bounding-box cuboid beyond the shape only adds empty volume and far surface: both P→X terms grow,
# X→P of the volume stays 0 (every point of X_V stays covered) and X→P of the surface grows as the cuboid's faces
# move away from the shape. Only the surface term's X→P and the two P→X terms push back; with α = β = 1 the
# surface P→X grows fastest.

# %%
for f in (1.0, 1.25, 1.5):
    surf, vol = terms(centre, half * f, 1.0, 1.0)
    print(f"scale {f:.2f}: surf P→X {surf['p_to_x'].item():.4f} X→P {surf['x_to_p'].item():.4f}   "
          f"vol P→X {vol['p_to_x'].item():.4f} X→P {vol['x_to_p'].item():.4f}")

# %% [markdown]
# ## 2. Raw versus normalised S_m
#
# With a single cuboid, normalised S_m = 1, so P→X is the plain mean sample distance. With `raw`, S_m is the
# cuboid's volume (8 s_x s_y s_z), so P→X becomes an integral over the cuboid: the mean distance times the volume.

# %%
_, vol_n = terms(centre, half, 1.2, 0.8, "normalized")
_, vol_r = terms(centre, half, 1.2, 0.8, "raw")
V = geometry.volume(half).item()
print(f"normalised {vol_n['p_to_x'].item():.5f}   raw {vol_r['p_to_x'].item():.5f}   normalised × volume {vol_n['p_to_x'].item() * V:.5f}")
assert np.isclose(vol_r["p_to_x"].item(), vol_n["p_to_x"].item() * V)

# %% [markdown]
# ## 3. Existence in Eq. 3
#
# With γ = (1, 0) the second cuboid has weight 0 and the product after the first existing cuboid is 0, so the second
# cannot matter. With γ = (0, 0) every weight is 0: "no cuboid exists" has probability 1 and costs nothing.

# %%
d = torch.rand(1, 5, 2, dtype=torch.float64)
only_first = losses.points_to_primitives(d[..., :1], torch.tensor([[1.0]], dtype=torch.float64))
both = losses.points_to_primitives(d, torch.tensor([[1.0, 0.0]], dtype=torch.float64))
none = losses.points_to_primitives(d, torch.tensor([[0.0, 0.0]], dtype=torch.float64))
print(only_first.item(), both.item(), none.item())
assert np.isclose(only_first.item(), both.item()) and none.item() == 0.0
