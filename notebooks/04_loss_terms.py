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
# # 04 · The loss terms: how a set of cuboids is scored against a shape
#
# **What you will understand.** The two directions of the Chamfer-style reconstruction loss, P→X (Eq. 1: every
# cuboid sample should lie near the shape) and X→P (Eq. 3: every shape point should lie near the closest *existing*
# cuboid), how the existence probabilities γ enter both, why fine2coarse scores the **volume** as well as the surface,
# and the abstraction loss L_abs that asks for Γ(φ) cuboids.
#
# **What it builds on.** 01 (Γ(φ)), 02 (cuboids, `sample_surface`, `sample_volume`, `point_cuboid_distance`) and
# 03 (the prepared shape collections in `data_samples/`).
#
# **Paper.** Section *Cuboid Shape Abstraction → Loss Formulation*: Eqs. 1–4 (after Paschalidou et al.), L_surf,
# L_vol, L_rec, L_abs and the final loss; the ablation "surface only" in *Ablation Study and Analysis*.
#
# Everything here calls `fine2coarse.losses`; the notebook only chooses inputs and draws them.
#
# **Runtime** (measured on 2 CPU cores shared with other work, one torch thread: `docs/results/course_times.json`):
# learner mode 10 to 23 s, fast mode (`F2C_FAST=1`) 11 to 20 s.

# %% tags=["parameters"]
import os

FAST = os.environ.get("F2C_FAST", "0") == "1"  # tests set F2C_FAST=1 (nothing here is heavy)
DATA = None                                      # None: the bundled data_samples/shapes
CATEGORY = "chair"

# %%
import numpy as np
import torch

from fine2coarse import geometry, losses, vis
from fine2coarse.config import preset

torch.manual_seed(0)
cfg = preset("paper")  # alpha, beta, lambda_vol, lambda_surf as in the paper

# %% [markdown]
# ## The paper's equations, and the functions that compute them
#
# **Eqs. 1–2, primitives → target.** *"To compute the loss from the primitives to the target [...] we compute the
# closest neighbor x of p_j^m [...] and its distance Δ_j^m. Next, we average the distance across all points of all
# cuboids as"*
#
# $$\mathcal{L}_{P \rightarrow X}(P, X) = \sum^M_{m=1} \frac{S_m}{J} \sum^J_{j=1} \Delta^m_j \gamma_m
# \qquad (1) \qquad\qquad \Delta_j^m = \min_{x \in X} \lVert x - p_j^m \rVert_2 \qquad (2)$$
#
# *"and weight its influence by its size S_m."* → `losses.primitives_to_points(prim_points, points, gamma, size)`;
# Δ_j^m comes from `losses.sample_distances`.
#
# **Eqs. 3–4, target → primitives.** *"Similarly, the loss from the target point cloud to the primitives X → P is
# computed as"*
#
# $$\mathcal{L}_{X \rightarrow P}(X, P) = \sum_{i = 1}^I \sum_{m=1}^M \Delta_i^m \gamma_m
#   \prod^{m-1}_{\bar{m}=1} (1-\gamma_{\bar{m}}) \qquad (3) \qquad\qquad
#   \Delta_i^m = \min_{p \in P^m} \lVert x_i - p \rVert_2 \qquad (4)$$
#
# *"where γ_m̄ is a shorthand notation to denote that there exists a primitive closer than primitive m"*: the m of
# Eq. 3 run over each point's cuboids sorted by distance. → `losses.points_to_primitives(prim_dist, gamma)`.
# **fine2coarse departs here twice:** it averages Eq. 3 over the points (mean over i, so the term does not grow with
# the number of points; the paper writes a sum), and it can replace Eq. 4's nearest *sample* by the exact
# point–cuboid distance (`x_to_p_distance="analytic"`, the cpu preset's choice: exact, and about ten times cheaper on
# a CPU; measured in `benchmarks/bench_train.py`). The section "Sampled versus analytic X→P" below compares the two.
#
# **S_m, L_surf and L_vol.** *"we compute the box size S_m to weight the loss either as the surface area or its
# volume"*:
#
# $$S_m = 8\,(s_x s_y + s_y s_z + s_z s_x) \ \text{(surface area, for } \mathcal{L}_{surf}) \qquad
#   S_m = 8\,s_x s_y s_z \ \text{(volume, for } \mathcal{L}_{vol})$$
#
# with s the half sizes. **Which size goes with which term is fine2coarse's reading:** the paper says "either ... or"
# and does not pair them; the code weights L_surf by the area and L_vol by the volume (`geometry.surface_area`,
# `geometry.volume`; `losses.size_weights` with the default
# `size_mode="raw"` uses them as they are, `"normalized"` divides by their sum over the cuboids, a choice the paper
# leaves open). *"we sample the surface of each primitive uniformly to obtain P_S and compare it with the target
# surface point cloud X_S"*, and the volume likewise:
#
# $$\mathcal{L}_{surf} = \alpha \mathcal{L}_{P \rightarrow X}(P_S, X_S) + \beta \mathcal{L}_{X \rightarrow P}(X_S, P_S)
# \qquad \mathcal{L}_{vol} = \alpha \mathcal{L}_{P \rightarrow X}(P_V, X_V) + \beta \mathcal{L}_{X \rightarrow P}(X_V, P_V)$$
#
# *"We weight both losses with default values α = 1.2 and β = 0.8"* → `losses.reconstruction_term("surf" | "vol", ...)`
# (P_S from `geometry.sample_surface`, P_V from `geometry.sample_volume`). Then
# $\mathcal{L}_{rec} = \lambda_{vol} \mathcal{L}_{vol} + \lambda_{surf} \mathcal{L}_{surf}$.
#
# **L_abs.** *"To follow Γ(φ) closely we use the binary cross entropy as the primitive abstraction loss"*
#
# $$\mathcal{L}_{abs} = \sum_i - t_i \log \gamma_i - (1 - t_i) \log (1 - \gamma_i),$$
#
# *"where t_i = 1 for Γ(φ) cuboids with the largest existence probability γ_i, otherwise t_i = 0."* →
# `losses.abstraction_targets(logits, count)` and `losses.abstraction_loss(logits, count)` (computed on the logits,
# which is the same BCE without log(0); count is the integer of notebook 01).
#
# **The final loss.** *"The final loss used to optimize the cuboid prediction network is a sum of the previously
# defined losses"*
#
# $$\mathcal{L} = \mathcal{L}_{rec} + \lambda_{abs} \mathcal{L}_{abs}
#   = \lambda_{vol} \mathcal{L}_{vol} + \lambda_{surf} \mathcal{L}_{surf} + \lambda_{abs} \mathcal{L}_{abs}$$
#
# with *"λ_vol = 1e1, λ_surf = 1e0 and λ_abs = 1e-3"* → `losses.total_loss(pred, X_S, X_V, cfg, count)`, every term
# averaged over the batch. (The cpu preset of notebook 06 raises λ_abs to 0.03; see there.)

# %% [markdown]
# ## A shape: X_S and X_V
#
# A prepared shape carries surface points X_S (with part labels) and volume points X_V, uniform inside the shape.
# `fine2coarse.course.shapes_dir()` finds the bundled collections through the package, whatever folder the kernel
# started in; if they are missing it raises an error that names the missing file (no silent stand-in shape).

# %%
from fine2coarse import course
from fine2coarse.data.dataset import ShapeDataset

DATA = course.resolve(DATA, course.shapes_dir())
ds = ShapeDataset(DATA, split="test", num_points=2048, num_volume_points=2048, train=False, category=CATEGORY)
item = ds[0]
XS, XV = item["surface_points"][None].double(), item["volume_points"][None].double()
print(f"{DATA}: {ds.records[0]['source']}: X_S {tuple(XS.shape)}, X_V {tuple(XV.shape)}")

# %% [markdown]
# ## One cuboid, every term
#
# `losses.reconstruction_term("surf" | "vol", r, t, s, γ, X, J, α, β)` samples J points on (or in) every cuboid and
# returns P→X (Eq. 1), X→P (Eq. 3, here with the exact point–cuboid distance of Eq. 4's limit) and
# α·P→X + β·X→P. Let us score one cuboid: the bounding box of the shape.

# %%
def terms(t, s, q=None, gamma=None, J=512, x_to_p="analytic", alpha=None, beta=None):
    """The six numbers for cuboids t (M, 3), s (M, 3), q (1, M, 4) (default identity), γ (1, M) (default 1)."""
    alpha = cfg.alpha if alpha is None else alpha
    beta = cfg.beta if beta is None else beta
    t = torch.as_tensor(t, dtype=torch.float64).reshape(1, -1, 3)
    s = torch.as_tensor(s, dtype=torch.float64).reshape(1, -1, 3)
    M = s.shape[1]
    q = torch.tensor([1.0, 0, 0, 0], dtype=torch.float64).expand(1, M, 4) if q is None else q
    gamma = torch.ones(1, M, dtype=torch.float64) if gamma is None else gamma
    gens = [torch.Generator().manual_seed(0)]
    surf = losses.reconstruction_term("surf", q, t, s, gamma, XS, J, alpha, beta, x_to_p, generators=gens)
    vol = losses.reconstruction_term("vol", q, t, s, gamma, XV, J, alpha, beta, x_to_p, generators=gens)
    return {"L_surf": surf["total"].item(), "surf P→X": surf["p_to_x"].item(), "surf X→P": surf["x_to_p"].item(),
            "L_vol": vol["total"].item(), "vol P→X": vol["p_to_x"].item(), "vol X→P": vol["x_to_p"].item()}


lo, hi = XS[0].min(0).values, XS[0].max(0).values
bbox_t, bbox_s = (lo + hi) / 2, (hi - lo) / 2
bbox = terms(bbox_t, bbox_s)
for k, v in bbox.items():
    print(f"{k:9s} {v:.4f}")
area, volume = geometry.surface_area(bbox_s).item(), geometry.volume(bbox_s).item()
print(f"S_m: area {area:.3f}, volume {volume:.4f};  mean sample distance = P→X / S_m: "
      f"surface {bbox['surf P→X'] / area:.3f}, volume {bbox['vol P→X'] / volume:.3f}")
assert bbox["vol X→P"] == 0.0  # every point of X_V lies inside the box

# %% [markdown]
# The bounding box covers every point, so **vol X→P is exactly 0** (every x ∈ X_V is inside the solid cuboid). Its
# two P→X terms are not 0, and their sizes need reading with care: with the default `size_mode="raw"`, P→X is S_m
# times the mean sample distance, an *integral* of the distance over the cuboid. vol P→X is the second smallest
# number printed only because the box's volume (S_m ≈ 0.16) is ten times smaller than its area (≈ 1.8); per sample,
# the volume samples lie about as far from X_V as the surface samples from X_S (≈ 0.09–0.1, the last line): much of
# the box is empty space between the legs and in front of the back. surf X→P is small-ish (the chair's points are on
# average 0.05 from the box's faces), surf P→X is the largest term: most of the box's surface is far from the chair.
#
# ## Move, turn and switch the cuboids
#
# Two cuboids against the shape. The first starts as the bounding box; move (t), resize (half-size s) and turn it
# (an angle about the up axis y), and set its existence γ. The second cuboid starts switched off (γ₂ = 0): give it a
# γ₂ > 0 and move it onto a part. α and β weigh the two directions as in L_surf and L_vol. The picture shows the
# cuboids (the opacity follows γ) with X_S; the table shows all six numbers. Try to make cuboid 1 fit the seat and
# cuboid 2 the back; watch how P→X (samples must lie near the shape: it charges each cuboid γ·S_m·its mean distance)
# and X→P (the shape must lie near the nearest *existing* cuboid) pull in opposite directions, and what γ₂ = 0.5
# does to X→P compared with γ₂ = 1.

# %%
def render(tx, ty, tz, sx, sy, sz, angle, gamma1, tx2, ty2, sx2, sy2, gamma2, alpha, beta):
    t = [[tx, ty, tz], [tx2, ty2, 0.0]]
    s = [[sx, sy, sz], [sx2, sy2, float(bbox_s[2])]]
    q = torch.tensor(np.stack([vis.axis_angle([0, 1, 0], angle), vis.axis_angle([0, 1, 0], 0)]))[None]
    g = torch.tensor([[gamma1, gamma2]], dtype=torch.float64)
    numbers = terms(t, s, q=q, gamma=g, J=256, alpha=alpha, beta=beta)
    plotter = vis.cuboid_plotter(vis.box_set(t[:1], s[:1], q[0, :1].numpy()), points=XS[0].numpy(),
                                 opacity=max(0.1, 0.6 * gamma1), window_size=(480, 360))
    if gamma2 > 0:
        vis.cuboid_plotter(vis.box_set(t[1:], s[1:], index=[1]), plotter=plotter, opacity=max(0.1, 0.6 * gamma2))
    rows = "".join(f"<tr><td>{k}</td><td>{v:.4f}</td></tr>" for k, v in numbers.items())
    return plotter, f"<table>{rows}</table>"


def movable_controls():
    c = {name: vis.float_slider(name, -0.5, 0.5, float(bbox_t[i])) for i, name in enumerate(("tx", "ty", "tz"))}
    c.update({name: vis.float_slider(name, 0.01, 0.5, float(bbox_s[i])) for i, name in enumerate(("sx", "sy", "sz"))})
    c["angle"] = vis.float_slider("angle about y (°)", -90, 90, 0.0, step=5)
    c["gamma1"] = vis.float_slider("γ₁", 0.0, 1.0, 1.0)
    c.update({"tx2": vis.float_slider("tx₂", -0.5, 0.5, 0.0), "ty2": vis.float_slider("ty₂", -0.5, 0.5, 0.2),
              "sx2": vis.float_slider("sx₂", 0.01, 0.5, 0.2), "sy2": vis.float_slider("sy₂", 0.01, 0.5, 0.2),
              "gamma2": vis.float_slider("γ₂ (0: off)", 0.0, 1.0, 0.0)})
    c["alpha"] = vis.float_slider("α", 0.0, 2.0, cfg.alpha, step=0.1)
    c["beta"] = vis.float_slider("β", 0.0, 2.0, cfg.beta, step=0.1)
    return c


panel = vis.slider_panel(render, movable_controls(), title="two cuboids against the shape")
panel

# %% [markdown]
# A slider move is a change of the control's value, so code can do the same. The check moves a second, hidden panel
# (so your sliders above stay where you put them): the picture and the numbers must change, and switching the second
# cuboid on where it is nearer to part of the shape must lower X→P.

# %%
probe = vis.slider_panel(render, movable_controls())
before, html_before = probe.pngs[0], probe.result[1]
probe.set(sy=0.05, angle=30.0)
assert probe.pngs[0] != before and probe.result[1] != html_before
probe.set(sy=float(bbox_s[1]), angle=0.0, sx=0.1, sz=0.1)      # cuboid 1 shrunk to the middle of the chair
off = terms([[float(bbox_t[0]), float(bbox_t[1]), float(bbox_t[2])], [0, 0.2, 0]], [[0.1, float(bbox_s[1]), 0.1],
            [0.2, 0.2, float(bbox_s[2])]], gamma=torch.tensor([[1.0, 0.0]], dtype=torch.float64))
on = terms([[float(bbox_t[0]), float(bbox_t[1]), float(bbox_t[2])], [0, 0.2, 0]], [[0.1, float(bbox_s[1]), 0.1],
           [0.2, 0.2, float(bbox_s[2])]], gamma=torch.tensor([[1.0, 1.0]], dtype=torch.float64))
print(f"surf X→P with cuboid 2 off {off['surf X→P']:.4f}, on {on['surf X→P']:.4f}")
assert on["surf X→P"] < off["surf X→P"]

# %% [markdown]
# ## A live 3D view
#
# The pictures above are PNG snapshots (they work everywhere). With `make lab`, PyVista's *trame* backend makes a 3D
# view live: rotate and zoom it with the mouse, and the slider below moves the cuboid inside the running view (the
# kernel renders, the view updates). Under the static backend (the headless tests) the view is one PNG and the
# slider only moves the cuboid in the kernel.

# %%
import ipywidgets as widgets
import pyvista as pv
from IPython.display import display

from fine2coarse.geometry import to_pyvista

live_backend = pv.global_theme.jupyter_backend  # "static" in the tests, "trame" with `make lab`
live = pv.Plotter(window_size=(560, 420), notebook=True)
vis.add_points(live, XS[0].numpy()[::2], color="black", size=3)
seat = to_pyvista(np.array([[1.0, 0, 0, 0]]), bbox_t.numpy()[None], (bbox_s.numpy() * [1.0, 0.15, 1.0])[None], [0])
live_actor = live.add_mesh(seat, color="tomato", opacity=0.7)
vis.y_up(live)
live_slider = vis.float_slider("live cuboid height", -0.4, 0.4, 0.0, step=0.02)
if live_backend in ("trame", "server", "client"):
    pv.set_jupyter_backend(live_backend)  # starts the kernel's trame server (once)
    live_view = live.show(jupyter_backend=live_backend, return_viewer=True)

    def _move_live(change):
        live_actor.position = (0.0, change["new"], 0.0)
        live.render()
        live_view.viewer.update()

    live_slider.observe(_move_live, names="value")
    display(widgets.VBox([live_slider, live_view]))
else:
    live_slider.observe(lambda change: setattr(live_actor, "position", (0.0, change["new"], 0.0)), names="value")
    display(live_slider)
    live.show()

# %% [markdown]
# ## Eq. 3 by hand: sort, then an exclusive cumulative product
#
# For one point x with distances Δ to M cuboids, sort them ascending; the k-th closest cuboid is the closest
# *existing* one with probability γ_(k)·Π_{j<k}(1 − γ_(j)). Eq. 3 is the expected distance under that probability.

# %%
dist = torch.tensor([[[0.30, 0.10, 0.20]]], dtype=torch.float64)  # one point, three cuboids
gamma = torch.tensor([[0.9, 0.5, 0.8]], dtype=torch.float64, requires_grad=True)
# sorted: cuboid 1 (0.10, γ 0.5), cuboid 2 (0.20, γ 0.8), cuboid 0 (0.30, γ 0.9)
by_hand = 0.10 * 0.5 + 0.20 * 0.8 * (1 - 0.5) + 0.30 * 0.9 * (1 - 0.5) * (1 - 0.8)
x_to_p = losses.points_to_primitives(dist, gamma)
print(x_to_p.item(), by_hand)
assert np.isclose(x_to_p.item(), by_hand)

# %% [markdown]
# What does X→P do to the γ? "No cuboid exists", with probability Π(1 − γ), costs nothing, so all γ = 0 is a
# minimum of Eq. 3. But training never goes there: near any state where some cuboids exist, Eq. 3 *rewards* the
# cuboid closest to a point for existing. Raising γ_(1) moves probability from the farther cuboids to the nearest one:
# ∂L/∂γ_(1) = Δ_(1) − (expected distance to the closest existing among the others), negative as long as those others
# exist with a fair probability. Only the farthest cuboids, whose γ just adds a chance of a large distance, are pushed
# down. So X→P alone prefers *more* cuboids near the shape (the paper: "L_rec is prone to maximizing the number of used
# primitives"), P→X charges every existing cuboid its γ·S_m·(mean distance), and L_abs asks for exactly Γ(φ).

# %%
x_to_p.backward()
print("∂(X→P)/∂γ for cuboids 0, 1, 2:", gamma.grad.numpy().round(3))
rest = 0.20 * 0.8 + 0.30 * 0.9 * (1 - 0.8)  # expected distance to the closest existing among cuboids 2 and 0
assert np.isclose(gamma.grad[0, 1].item(), 0.10 - rest) and gamma.grad[0, 1] < 0  # the nearest cuboid: exist more
assert gamma.grad[0, 0] > 0                                                       # the farthest: exist less

# %% [markdown]
# ## Sampled versus analytic X→P
#
# The paper's Δ_i^m (Eq. 4) is the distance from x_i to the *nearest of cuboid m's J samples*. fine2coarse can use
# the exact distance to the cuboid instead (`x_to_p_distance="analytic"`); the sampled one is never smaller and
# approaches it as J grows.

# %%
for J in (16, 64, 256, 1024):
    sampled = terms(bbox_t, bbox_s * 0.5, J=J, x_to_p="sampled")
    print(f"J = {J:5d}   surf X→P sampled {sampled['surf X→P']:.4f}")
print(f"analytic     surf X→P          {terms(bbox_t, bbox_s * 0.5)['surf X→P']:.4f}")

# %% [markdown]
# ## Why the volume matters: thin cuboids
#
# The paper's ablation trains with L_surf only and gets thin, plate-like cuboids. To see why, compare a solid box
# (one cuboid) with six thin plates on its faces, both scored against the box's X_S and X_V.

# %%
box_t, box_s = torch.zeros(1, 3, dtype=torch.float64), torch.full((1, 3), 0.15, dtype=torch.float64)
q1 = torch.tensor([[[1.0, 0, 0, 0]]], dtype=torch.float64)
XS_box = geometry.sample_surface(q1, box_t[None], box_s[None], 2048, generator=torch.Generator().manual_seed(1))[0]
XV_box = geometry.sample_volume(q1, box_t[None], box_s[None], 2048, generator=torch.Generator().manual_seed(2))[0]
plates_t, plates_s = [], []
for axis in range(3):
    for side in (-1, 1):
        t_, s_ = [0.0] * 3, [0.15] * 3
        t_[axis], s_[axis] = side * 0.15, 0.005
        plates_t.append(t_), plates_s.append(s_)


def box_terms(t, s):
    t = torch.tensor(t, dtype=torch.float64).reshape(1, -1, 3)
    s = torch.tensor(s, dtype=torch.float64).reshape(1, -1, 3)
    M = s.shape[1]
    q, g = q1.expand(1, M, 4), torch.ones(1, M, dtype=torch.float64)
    gens = [torch.Generator().manual_seed(3)]
    surf = losses.reconstruction_term("surf", q, t, s, g, XS_box, 1200 // M, cfg.alpha, cfg.beta, "analytic", generators=gens)
    vol = losses.reconstruction_term("vol", q, t, s, g, XV_box, 1200 // M, cfg.alpha, cfg.beta, "analytic", generators=gens)
    return {"surf P→X": surf["p_to_x"].item(), "surf X→P": surf["x_to_p"].item(),
            "vol P→X": vol["p_to_x"].item(), "vol X→P": vol["x_to_p"].item()}


solid, hollow = box_terms([[0, 0, 0]], [[0.15] * 3]), box_terms(plates_t, plates_s)
for k in solid:
    print(f"{k:9s} solid box {solid[k]:.4f}   six thin plates {hollow[k]:.4f}")

# %% [markdown]
# Read the table term by term. **surf X→P** is tiny for both: every surface point of the box lies within a plate's
# thickness of a plate, so the term that pulls cuboids onto the shape's surface barely tells a hollow of plates from
# the solid. **surf P→X** is larger for the plates only because they have twice the area (both sides of every plate
# lie on the shape's surface, within their thickness). **vol X→P** is where they differ completely: the inside of the
# box is far from every plate. Without L_vol nothing asks a cuboid to fill the inside of a part, so thin cuboids that
# only trace the surface cost about as much as solid ones: the degeneration of the paper's surface-only ablation.
# L_vol (weighted λ_vol = 10 in the paper) makes the plates expensive.

# %% [markdown]
# ## The abstraction loss
#
# L_abs is a binary cross-entropy on the existence logits with target 1 for the Γ(φ) cuboids of largest γ
# (ties go to the lower latent index) and 0 for the rest; it is summed over cuboids and averaged over the batch.

# %%
logits = torch.tensor([[2.0, -1.0, 0.5, 0.5, -3.0]])
print("targets for count 3:", losses.abstraction_targets(logits, 3).tolist())
print("L_abs:", losses.abstraction_loss(logits, 3).item())

# %% [markdown]
# ## Implement it
#
# Three functions to write in numpy (float64); each checker cell runs yours and the package's (`fine2coarse.losses`)
# on random inputs and prints what differs. A stub that still raises `NotImplementedError` is skipped.
#
# **★ Eq. 1, primitives → points.** `prim_points` (B, M, J, 3) are the cuboid samples p_j^m, `points` (B, N, 3) the
# target X, `gamma` (B, M), `size` (B, M) the S_m as given. Return L_{P→X} per shape, (B,): Δ_j^m is the distance
# of p_j^m to its nearest target point (Eq. 2).

# %%
def my_primitives_to_points(prim_points, points, gamma, size):
    raise NotImplementedError  # your code: (B,)


# %%
from fine2coarse.course import check_exercise


def torch_fn(fn):
    """The package's torch function on numpy float64 arrays (ints pass through), the result as numpy."""
    return lambda *a: fn(*[torch.from_numpy(x) if isinstance(x, np.ndarray) else x for x in a]).numpy()


rng = np.random.default_rng(4)
cases = [(rng.normal(size=(B, M, J, 3)), rng.normal(size=(B, N, 3)), rng.uniform(0, 1, (B, M)),
          rng.uniform(0.1, 2, (B, M))) for B, M, J, N in ((1, 1, 5, 7), (2, 4, 16, 50), (3, 9, 8, 120))]
check_exercise(my_primitives_to_points, torch_fn(losses.primitives_to_points), cases,
               name="my_primitives_to_points")

# %% [markdown]
# **★★ Eq. 3, points → primitives.** `prim_dist` (B, N, M) holds Δ_i^m (Eq. 4), `gamma` (B, M). Return L_{X→P} per
# shape, (B,), averaged over the N points as fine2coarse does: for every point sort its M distances, weight the
# k-th closest cuboid by γ_(k) Π_{j<k} (1 − γ_(j)) and sum. Equal distances keep their cuboid order (a stable sort).

# %%
def my_points_to_primitives(prim_dist, gamma):
    raise NotImplementedError  # your code: (B,)


# %%
cases = [(rng.uniform(0, 1, (B, N, M)), rng.uniform(0, 1, (B, M))) for B, N, M in ((1, 5, 1), (2, 40, 6), (3, 64, 12))]
cases.append((np.round(rng.uniform(0, 1, (2, 30, 5)), 1), np.array([[1, 0, 0.5, 0.5, 1], [0, 0, 0, 0, 0.9]])))
check_exercise(my_points_to_primitives, torch_fn(losses.points_to_primitives), cases, name="my_points_to_primitives")

# %% [markdown]
# **★★ The L_abs targets.** `logits` (B, M) are the existence logits, `count` the integer Γ(φ). Return t (B, M):
# 1.0 for the `count` cuboids of largest γ in each shape, 0.0 for the rest; among equal logits the lower latent
# position wins. The last cases have ties, a count of 0 and a count above M.

# %%
def my_abstraction_targets(logits, count):
    raise NotImplementedError  # your code: (B, M) of 0.0 / 1.0


# %%
cases = [(rng.normal(size=(B, M)), k) for B, M, k in ((1, 5, 2), (4, 16, 7), (3, 128, 10))]
cases += [(np.round(rng.normal(size=(3, 12)), 0), 5), (rng.normal(size=(2, 6)), 0), (rng.normal(size=(2, 6)), 9)]
check_exercise(my_abstraction_targets, torch_fn(losses.abstraction_targets), cases, name="my_abstraction_targets")

# %% [markdown]
# ## Departures from the paper
#
# The readings and changes of this lesson's code where the paper is vague (the DECISION notes of
# `fine2coarse.losses` and `fine2coarse.config`):
#
# - **Which size weights which term**: the paper computes S_m "either as the surface area or its volume"; the code
#   weights L_surf by the area and L_vol by the volume.
# - **S_m as given** (`Config.primitive_size_weight`): "the paper weights by 'its size S_m' (area or volume)
#   without a normalisation; we take it literally ('raw')". `"normalized"` (S_m / Σ S_m, as superquadric_parsing)
#   is the alternative.
# - **Eq. 3 averaged over the points**, not summed: the term does not grow with the number of points.
# - **Eq. 4 exact** (`x_to_p_distance="analytic"`, the cpu preset): the exact point–cuboid distance replaces the
#   nearest sample; `"sampled"` is the paper.
# - **Sample density** (`Config.primitive_samples`): "the paper keeps the sample density constant; we keep
#   M_active * J = this total".
# - **Ties in L_abs**: equal logits go to the lower latent position (a stable sort); the paper does not say.

# %% [markdown]
# ## Summary
#
# - P→X (Eq. 1) weighs each cuboid's mean sample distance by its size S_m (here area for L_surf, volume for L_vol) and by
#   γ_m: an integral of the distance over the cuboids, so cuboids that stick out of the shape pay for it.
# - X→P (Eq. 3) sorts each point's cuboid distances and weights the k-th by γ_(k)·Π_{j<k}(1 − γ_(j)): the expected
#   distance to the closest existing cuboid. It rewards the nearest cuboid of every point for existing, so the
#   reconstruction loss prefers many cuboids; L_abs is what asks for Γ(φ) of them.
# - The surface terms barely tell a solid from a hollow of plates; the volume terms can, which is why the paper adds L_vol.
#
# ## Exercises
#
# 1. **★★ α and β move the best size.** P→X and X→P themselves do not depend on α and β; their weighted sum does,
#    and so does the size that minimises it. Centre one cuboid on the shape's bounding box, scale its half sizes by
#    f from 0.3 to 1.3, and find the f that minimises λ_surf L_surf + λ_vol L_vol for (α, β) = (1.2, 0.8) (the
#    paper), (1, 1) and (0.8, 1.2). Which way does a larger α move the best cuboid, and why? Which direction
#    dominates when the cuboid grows beyond the shape?
# 2. ★ For the bounding-box cuboid, compute vol P→X with `size_mode="normalized"` (S_m divided by its sum over the
#    cuboids, see `losses.size_weights`) and explain the difference to the default (S_m = the volume itself).
# 3. ★ With two cuboids and γ = (1, 0) the second should not matter in Eq. 3. Check it numerically, then set γ = (0, 0)
#    and explain why the loss is 0.
#
# Solutions: `notebooks/solutions/04_loss_terms_solutions.py`.
