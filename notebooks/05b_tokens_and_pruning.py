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
# # 05b · The architecture: tokens, parameters, ablations and pruning
#
# **What you will understand.** How big each block of the network is (its tokens and parameters, the loaded cpu-size
# network beside the paper's), what the paper's two architecture ablations change, and how pruning a cuboid latent
# takes its token out of the second ViT: which cuboids change, and what it saves.
#
# **What it builds on.** 05 (the blocks one by one: FPS centres, patches, f_l, f_g, the latents l_c, ViT 2 and the
# heads). This notebook runs the same network forward on the same shape.
#
# **Paper.** Section *Cuboid Shape Abstraction → Architecture Design*, the pruning of latents at the end of
# *Abstraction loss*, *Hyper-Parameters* (two ViTs of 6 layers, width 128) and the architecture ablation of
# *Ablation Study and Analysis* ([l_c, f_l] in one ViT; no l_c at all).
#
#     X_S (B, P, 3) ──FPS + KNN + PointNet──▶ f_l (B, N, D) ──ViT 1──▶ f_g (B, N, D)
#     [f_g, l_c] (B, N + M, D) ──ViT 2──▶ keep the last M tokens ──▶ f_c (B, M, D) ──heads──▶ r, t, s, γ
#
# Letters: B batch, P input points, N centres (shape tokens), K neighbours, D token width, M active cuboid latents,
# H attention heads, T tokens in a ViT.
#
# **Runtime** (measured on 2 CPU cores shared with other work, one torch thread: `docs/results/course_times.json`):
# learner mode 12 to 33 s, fast mode (`F2C_FAST=1`) 8 to 18 s.

# %% tags=["parameters"]
import os

FAST = os.environ.get("F2C_FAST", "0") == "1"  # tests set F2C_FAST=1: fewer shapes and repetitions
CATEGORY = "chair"                              # which category's checkpoint and test shapes to use
DATA = None                                     # None: the bundled data_samples/shapes
CHECKPOINTS = None                              # None: the shipped data_samples/checkpoints
SHAPE = 0                                       # which test shape to look at
PRUNE_SHAPES = 4 if FAST else 8                 # test shapes whose largest γ decide which latents are pruned
REPEATS = 3 if FAST else 20                     # forward passes timed before and after pruning

# %%
from fine2coarse import course  # every path through the package, whatever folder the kernel starts in

DATA = course.resolve(DATA, course.shapes_dir())
CHECKPOINTS = course.resolve(CHECKPOINTS, course.checkpoints_dir())

# %%
import copy
import time

import pyvista as pv
import torch

from fine2coarse import vis
from fine2coarse.config import preset
from fine2coarse.cuboids import CuboidSet
from fine2coarse.model import build_model, count_parameters
from fine2coarse.train import prune_decision

torch.set_grad_enabled(False)  # this notebook only runs the network forward
_ = torch.manual_seed(0)

# %% [markdown]
# ## The network and the shape
#
# We load the shipped checkpoint of the category if it is there (`make checkpoints` writes it). Without it we build
# an **untrained** network with the `cpu` preset: every token count, tensor shape and parameter count below is then
# exactly that of the trained network, but the features, the attention and the cuboids come from random weights.

# %%
model, cfg, meta, TRAINED = course.lesson_network(CHECKPOINTS, CATEGORY)
item, record, X, labels, part_names, ds = course.lesson_shape(DATA, CATEGORY, SHAPE, cfg)  # X: (1, N, 3) X_S

# %% [markdown]
# ## The forward pass, as in 05
#
# The tokens of ViT 2 are [f_g, l_c]: N shape tokens and the M active cuboid latents. We keep its attention weights
# (`return_weights=True`, notebook 05) for the pruning section.

# %%
N = cfg.num_centres
f_l, _ = model.encoder(X)                          # (1, N, D)
f_g = model.vit1(f_l)                              # (1, N, D)
active = model.active_index()                      # (M,) global latent indices
M = len(active)
_, maps = model.vit2(torch.cat([f_g, model.latents[active][None]], 1), return_weights=True)  # per layer (1, H, T, T)
full = model(X)
print(f"N = {N} shape tokens, M = {M} of {model.num_latents} latents active; ViT 2 on N + M = {N + M} tokens, "
      f"{len(maps)} layers of attention {tuple(maps[0].shape)}")

# %% [markdown]
# ## 1. Tokens and parameters per block
#
# The loaded network beside the paper's (preset `paper`: N = 128, K = 32, D = 128, 2 × 6 layers, κ_max = 128).

# %%
def block_table(cfg, model):
    N, D, M = cfg.num_centres, cfg.width, int(model.active.sum())
    P = cfg.num_points
    rows = [
        ("input X_S", "", f"(B, {P}, 3)", 0),
        ("encoder: FPS + KNN + PointNet", f"{N} patches × {cfg.num_neighbours}", f"f_l (B, {N}, {D})",
         count_parameters(model.encoder)),
        (f"ViT 1 ({cfg.encoder_layers} layers)", f"{N}", f"f_g (B, {N}, {D})", count_parameters(model.vit1)),
        ("cuboid latents l_c", f"{M} active of {model.num_latents}", f"(B, {M}, {D})", model.latents.numel()),
        (f"ViT 2 ({cfg.decoder_layers} layers)", f"{N} + {M} = {N + M}", f"f_c (B, {M}, {D})",
         count_parameters(model.vit2)),
        ("heads r, t, s, γ", f"{M}", f"(B, {M}, 4 + 3 + 3 + 1)", count_parameters(model.heads)),
    ]
    total = count_parameters(model)
    cells = "".join(f"<tr><td>{a}</td><td>{b}</td><td>{c}</td><td style='text-align:right'>{p:,}</td></tr>"
                    for a, b, c, p in rows)
    return (f"<table><tr><th>block</th><th>tokens in</th><th>output</th><th>parameters</th></tr>{cells}"
            f"<tr><td><b>total</b></td><td></td><td></td><td style='text-align:right'><b>{total:,}</b></td></tr>"
            "</table>"), total


from IPython.display import HTML, display

paper_cfg = preset("paper")
paper_model = build_model(paper_cfg)
for name, (c, m) in {"loaded": (cfg, model), "paper": (paper_cfg, paper_model)}.items():
    html, total = block_table(c, m)
    display(HTML(f"<p><b>{name}</b> ({'trained' if name == 'loaded' and TRAINED else 'untrained' if name == 'loaded' else 'preset'}):"
                 f" {total:,} parameters</p>" + html))

# %% [markdown]
# Most parameters sit in the two ViTs; the latents are a small table (κ_max × D). Attention costs grow with the
# square of the token count T, so ViT 2's N + M tokens (256 at the start of a paper run) shrink as latents are pruned.
#
# ## 2. The ablation switches: `cfg.architecture`
#
# * `two_vits` — the paper's model above.
# * `single_vit` — the ablation "[l_c, f_l]": one ViT with twice the layers on the latents and the *local* tokens
#   directly; the first M outputs are the cuboid features.
# * `no_latents` — no l_c at all: one large ViT on f_l, and *every* output token is a cuboid (so κ_max must equal N,
#   and cuboid m belongs to the m-th FPS centre; there is no fixed latent per cuboid across shapes).
#
# The paper found (planes) that `no_latents` diverges and that 80 % of `single_vit` runs did not converge (the others
# were similar to `two_vits`). Here we only build each variant on the loaded configuration and run it once.

# %%
for arch in ("two_vits", "single_vit", "no_latents"):
    changes = {"architecture": arch}
    if arch == "no_latents":
        changes["kappa_max"] = cfg.num_centres
    c = cfg.replace(**changes)
    torch.manual_seed(0)
    m = build_model(c).eval()
    out = m(X)
    vits = [v for v in (m.vit1, m.vit2) if v is not None]
    tokens = {"two_vits": f"ViT 1: {c.num_centres}, ViT 2: {c.num_centres} + {c.kappa_max}",
              "single_vit": f"{c.kappa_max} + {c.num_centres}", "no_latents": f"{c.num_centres}"}[arch]
    print(f"{arch:10s} ViTs: {len(vits)} with {[len(v.blocks) for v in vits]} layers; tokens {tokens:26s}"
          f" cuboids M = {out['existence'].shape[1]:3d}; parameters {count_parameters(m):,}")

# %%
try:  # no_latents with kappa_max != N is refused with a clear message
    build_model(cfg.replace(architecture="no_latents"))
except ValueError as e:
    print("ValueError:", e)

# %% [markdown]
# ## 3. Pruning drops cuboid tokens
#
# After every training epoch, a latent whose γ stayed below `cfg.prune_threshold` (0.01) on *every* training shape is
# switched off in `model.active` (never fewer than κ_min stay). A pruned latent is not even read: its token is left
# out of ViT 2, so it costs nothing and gets no gradient, and the global indices of the others do not change.
#
# A trained checkpoint has already been pruned by its training. Here we prune a copy by hand, harder than training
# ever would (training never goes below κ_min): we keep the half of the latents with the largest γ over a few test
# shapes, and look at what changes.

# %%
kappa_min = cfg.kappa_min_for(CATEGORY)
batch = torch.stack([ds[i]["surface_points"] for i in range(min(PRUNE_SHAPES, len(ds)))])
max_gamma = model(batch)["existence"].max(0).values           # (M,) largest γ of each latent over the shapes
print(f"{M} of {model.num_latents} latents are active" + (" (pruned in training)" if M < model.num_latents else "")
      + f"; the training rule (γ < {cfg.prune_threshold} on every shape, at least κ_min = {kappa_min} stay) would drop"
      f" {int((~prune_decision(max_gamma, cfg.prune_threshold, kappa_min)).sum())} more on these {len(batch)} shapes")
keep = torch.zeros(M, dtype=torch.bool)
keep[torch.argsort(max_gamma, descending=True)[: (M + 1) // 2]] = True  # by hand: the better half stays
pruned = copy.deepcopy(model)
pruned.prune(keep)
after = pruned(X)
print(f"pruned by hand: {M} → {int(pruned.active.sum())} active latents; ViT 2 tokens {N + M} → "
      f"{N + int(pruned.active.sum())}")
print("indices kept are a subset, unchanged:", set(after["index"].tolist()) <= set(active.tolist()))

# %% [markdown]
# The cuboids that stay are *almost* the same: through self-attention each cuboid token also read the tokens that
# are now gone. The change is small where the dropped tokens got little attention.

# %%
kept_pos = torch.nonzero(keep).squeeze(-1)
dropped_share = torch.stack([w[0, :, N + kept_pos][..., N + torch.nonzero(~keep).squeeze(-1)].sum(-1).mean()
                             for w in maps]) if bool((~keep).any()) else torch.zeros(len(maps))
shift = (after["translation"][0] - full["translation"][0, kept_pos]).norm(dim=-1)
print("attention of kept cuboid tokens on the dropped ones, per layer:", dropped_share.numpy().round(3))
print(f"change of the kept cuboids' centres: median {float(shift.median()):.4f}, max {float(shift.max()):.4f}"
      " (unit-diagonal shapes)")


def fastest_ms(fn, repeats=REPEATS):
    """The fastest of `repeats` calls of fn(), in ms (the minimum is the least disturbed by other work)."""
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1000 * min(times)


M2 = int(pruned.active.sum())
print(f"fastest of {REPEATS} on this machine, a batch of {len(batch)} shapes:")
print(f"  whole network: {fastest_ms(lambda: model(batch)):.1f} ms with {M} latents, "
      f"{fastest_ms(lambda: pruned(batch)):.1f} ms with {M2} (the encoder's FPS and ViT 1 do not change)")
print(f"  ViT 2 alone:   {fastest_ms(lambda: model.vit2(torch.randn(len(batch), N + M, cfg.width))):.2f} ms on {N + M}"
      f" tokens, {fastest_ms(lambda: model.vit2(torch.randn(len(batch), N + M2, cfg.width))):.2f} ms on {N + M2}")
pv2, pn = paper_model.vit2, paper_cfg.num_centres
print(f"  paper sizes, ViT 2: {fastest_ms(lambda: pv2(torch.randn(len(batch), pn + 128, 128))):.1f} ms on "
      f"{pn} + 128 tokens (the start), {fastest_ms(lambda: pv2(torch.randn(len(batch), pn + 7, 128))):.1f} ms on "
      f"{pn} + 7 (the end of a run)")

# %%
before = CuboidSet(*(full[k][0].double().numpy() for k in ("rotation", "translation", "half_size", "existence")),
                   active.numpy())
kept = CuboidSet(*(after[k][0].double().numpy() for k in ("rotation", "translation", "half_size", "existence")),
                 after["index"].numpy())
pl = pv.Plotter(shape=(1, 2), window_size=(900, 400), off_screen=pv.OFF_SCREEN)
pl.subplot(0, 0)
vis.cuboid_plotter(before.existing(), plotter=pl, opacity=0.7, title=f"before: {M} latents, gamma > 0.5 shown")
vis.y_up(pl)
pl.subplot(0, 1)
vis.cuboid_plotter(kept.existing(), plotter=pl, opacity=0.7, title=f"after pruning: {len(kept)} latents, gamma > 0.5 shown")
vis.y_up(pl)
pl.link_views()
pl.show()

# %% [markdown]
# ### Prune as hard as you like
#
# The slider sets how many latents stay (those of largest γ over the shapes above, as by hand before). Each move
# prunes a fresh copy of the network, runs it on the shape and redraws the cuboids with γ > 0.5; the numbers below
# the view say how far the kept cuboids moved and how much attention they paid to the dropped tokens. A trained
# checkpoint is already pruned to the latents it uses, so every latent dropped here held a part: watch how the
# others move, and whether one of them takes over the part that lost its cuboid.

# %%
by_gamma = torch.argsort(max_gamma, descending=True)  # positions, the most likely latent first


def prune_to(n):
    """A copy of the network with the n active latents of largest max γ; -> (copy, keep (M,) bool)."""
    keep = torch.zeros(M, dtype=torch.bool)
    keep[by_gamma[:n]] = True
    net = copy.deepcopy(model)
    net.prune(keep)
    return net, keep


def draw_pruned(plotter, kept_latents):
    net, keep = prune_to(kept_latents)
    out = net(X)
    cs = CuboidSet(*(out[k][0].double().numpy() for k in ("rotation", "translation", "half_size", "existence")),
                   out["index"].numpy())
    vis.cuboid_plotter(cs.existing(), points=X[0].numpy()[::2], point_size=2, plotter=plotter, opacity=0.8)
    moved = (out["translation"][0] - full["translation"][0, torch.nonzero(keep).squeeze(-1)]).norm(dim=-1)
    seen = torch.stack([w[0, :, N + torch.nonzero(keep).squeeze(-1)][..., N + torch.nonzero(~keep).squeeze(-1)]
                        .sum(-1).mean() for w in maps]).mean() if bool((~keep).any()) else torch.tensor(0.0)
    return (f"{kept_latents} of {M} latents kept, {len(cs.existing())} cuboids with γ > 0.5; kept centres moved by "
            f"median {float(moved.median()):.4f}, max {float(moved.max()):.4f}; attention on the dropped tokens "
            f"{float(seen):.3f} (mean over layers)")


pruning_view = vis.live_scene(draw_pruned, kept_latents=vis.int_slider("latents kept", 1, M, (M + 1) // 2),
                              title="pruning ViT 2's cuboid tokens", window_size=(560, 420))
pruning_view

# %% [markdown]
# A slider move from code does the same (this check moves a second, hidden copy of the view): keeping every latent
# changes nothing, and keeping one moves the kept cuboid.

# %%
probe = vis.live_scene(draw_pruned, kept_latents=vis.int_slider("latents kept", 1, M, M), live=False)
assert "moved by median 0.0000, max 0.0000" in probe.text, probe.text
before_png = probe.pngs[0]
probe.set(kept_latents=1)
assert probe.pngs[0] != before_png and "1 of" in probe.text
print(probe.text)

# %% [markdown]
# ## Implement it
#
# **★ The pruning rule.** `my_prune_decision(max_gamma, threshold, kappa_min)`: `max_gamma` (M,) is each active
# latent's largest γ over the training shapes. Return keep (M,) bool: a latent stays when its max γ ≥ `threshold`;
# when fewer than κ_min would stay, the κ_min latents of largest max γ stay instead (ties: the lower position
# first); with M ≤ κ_min every latent stays. The checker compares it with `train.prune_decision` on random γ (some
# with ties).

# %%
def my_prune_decision(max_gamma, threshold, kappa_min):
    raise NotImplementedError  # your code: a (M,) bool tensor


# %%
from fine2coarse.course import check_exercise

gen = torch.Generator().manual_seed(5)
prune_cases = [(torch.rand(m, generator=gen) ** p, 0.01, k) for m, p, k in ((16, 1, 4), (16, 8, 4), (32, 20, 8),
                                                                              (6, 3, 8), (12, 50, 3))]
prune_cases.append((torch.tensor([0.5, 0.001, 0.3, 0.3, 0.3, 0.002]), 0.4, 3))  # ties at the cut
check_exercise(lambda g, t, k: my_prune_decision(g, t, k).double(),
               lambda g, t, k: prune_decision(g, t, k).double(), prune_cases, name="my_prune_decision")

# %% [markdown]
# **★★ Parameters by hand.** `my_vit_parameters(D, heads, mlp_ratio, layers)`: the number of parameters of one of
# the network's ViTs (`fine2coarse/transformer.py`: read `Attention`, `Block` and `ViT`) as a formula in the width
# D, the head count H (head width D // H), the MLP ratio and the number of layers. The checker builds ViTs of random
# sizes and counts their parameters with `count_parameters`.

# %%
def my_vit_parameters(D, heads, mlp_ratio, layers):
    raise NotImplementedError  # your code: an int


# %%
from fine2coarse.transformer import ViT

vit_cases = [(64, 4, 2.0, 2), (128, 8, 4.0, 6), (96, 6, 2.0, 1), (80, 8, 1.5, 3), (48, 5, 3.0, 0)]
check_exercise(my_vit_parameters, lambda D, H, r, n: count_parameters(ViT(D, n, H, r)), vit_cases,
               name="my_vit_parameters")

# %% [markdown]
# ## Departures from the paper
#
# The readings of this lesson's code where the paper gives no rule (`fine2coarse/config.py`, `model.py`, `train.py`):
#
# - **The pruning rule.** The paper says only that "pruning a single primitive affects some portions of the shape
#   and will force other neighboring primitives to approximate the affected region". Here a latent is masked when
#   its γ stays below `prune_threshold` (0.01: "mask latents with gamma below this on every training shape"),
#   checked after every epoch, never below κ_min ("when fewer than kappa_min would stay, the kappa_min latents of
#   largest max gamma stay", `train.prune_decision`), and a masked latent's token leaves ViT 2.
# - **The ablations.** `single_vit` and `no_latents` use "only one large ViT with twice the number of layers" as the
#   paper says (encoder_layers + decoder_layers); that `no_latents` then predicts one cuboid per FPS centre, so
#   κ_max must equal N, is our reading of "all output tokens of the ViT".
# - **The sizes.** The loaded network is the `cpu` preset (N = 64, K = 16, D = 64, 2 + 2 layers, κ_max = 32), not
#   the paper's; 06 says why.

# %% [markdown]
# ## Summary
#
# - Most parameters sit in the two ViTs; the latents are a small table (κ_max × D); attention costs grow with the
#   square of the token count N + M of ViT 2.
# - `cfg.architecture` selects the paper's model or its two ablations (`single_vit`, `no_latents`).
# - Pruning switches latents off in `model.active`: their tokens leave ViT 2, the other indices stay, and the kept
#   cuboids change only as much as they attended to the dropped tokens.
#
# ## Exercises
#
# 1. **★ Where pruning starts to hurt.** With the slider (or `prune_to(n)`), find the smallest number of kept
#    latents for which every kept cuboid's centre moves by less than 1 % of the diagonal. Compare it with the number
#    of cuboids with γ > 0.5 and with κ_min. Why is the answer what it is for a trained checkpoint?
# 2. **★★ Parameters at the paper's size.** With your `my_vit_parameters`, how many parameters do the paper's two
#    ViTs have, and which share of the whole paper network is that? How does the share change with D?
#
# Solutions: `notebooks/solutions/05b_tokens_and_pruning_solutions.py`.
