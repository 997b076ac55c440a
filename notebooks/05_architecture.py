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
# # 05 · The architecture: what each block sees
#
# **What you will understand.** How the network turns a point cloud X_S into cuboids, block by block, on a real
# shape: the N furthest-point-sampled centres, the K-nearest-neighbour patches around them, the local tokens f_l of
# the patch PointNet, the global tokens f_g of the first ViT, the learnable cuboid latents l_c that join them in the
# second ViT, the attention from cuboid tokens to shape tokens, and the shared heads that read r, t, s and γ off
# the cuboid features f_c. (The sizes of the blocks, the paper's architecture ablations and pruning follow in
# `05b_tokens_and_pruning`.)
#
# **What it builds on.** 02 (a cuboid is p = [r, t, s, γ]), 03 (prepared datasets and `ShapeDataset`), 04 (the loss
# terms that train this network; here we only run it forward).
#
# **Paper.** Section *Cuboid Shape Abstraction → Architecture Design* (Fig. "Architecture overview"; *Local shape
# features*: FPS to N = 128 centres, K = 32 neighbours, f_l ∈ ℝ^{N×128}; *Global shape features* f_g;
# *Abstract cuboid features*: [f_g, l_c] through a second ViT, l_c ∈ ℝ^{M×128}; *Predicted cuboid primitives*),
# *Hyper-Parameters* (two ViTs of 6 layers, width 128).
#
#     X_S (B, P, 3) ──FPS + KNN + PointNet──▶ f_l (B, N, D) ──ViT 1──▶ f_g (B, N, D)
#     [f_g, l_c] (B, N + M, D) ──ViT 2──▶ keep the last M tokens ──▶ f_c (B, M, D) ──heads──▶ r, t, s, γ
#
# Letters: B batch, P input points, N centres (shape tokens), K neighbours, D token width, M active cuboid latents,
# H attention heads, T tokens in a ViT.
#
# **Runtime** (measured on 2 CPU cores shared with other work, one torch thread: `docs/results/course_times.json`):
# learner mode 11 to 22 s, fast mode (`F2C_FAST=1`) 11 to 20 s.

# %% [markdown]
# ## The paper's architecture in formulas, and the code for each step
#
# The paper writes no numbered equations for the network; its sentences define each map, and fine2coarse implements
# each in one place (the cpu preset's sizes in brackets: N = 64 centres, K = 16 neighbours, D = 64, M = κ_max = 32).
#
# **Local shape features.** *"we select a subset of N points using furthest point sampling. Next, for each selected
# sample we compute the K nearest neighbors to extract a point cloud patch, which is finally embedded into the latent
# space using a small PointNet to obtain a local shape feature f_l ∈ ℝ^{N×128}"*:
#
# $$c = \mathrm{FPS}_N(X_S), \qquad f_l^n = \mathrm{MLP}_2\Big(\max_{k \le K} \mathrm{MLP}_1\big(\mathrm{emb}(x_{n,k} - c_n)\big)\Big)
#   + W\,\mathrm{emb}(c_n), \qquad f_l \in \mathbb{R}^{N \times D}$$
#
# with x_{n,k} the K nearest points of centre c_n and emb a Fourier embedding (3DILG's encoder, which the paper
# refers to). → `encoder.furthest_point_sampling`, `encoder.k_nearest_neighbours`, `encoder.PatchEncoder`.
#
# **Global shape features.** *"To obtain global shape features f_g ∈ ℝ^{N×128} we pass f_l through a small Vision
# Transformer (ViT)"*: $f_g = \mathrm{ViT}_1(f_l)$, each of its blocks
# $x \leftarrow x + \mathrm{Attn}(\mathrm{LN}(x)),\ x \leftarrow x + \mathrm{MLP}(\mathrm{LN}(x))$ with
# $\mathrm{Attn}(x) = \mathrm{softmax}\big(q k^\top / \sqrt{d}\big)\, v$ per head. → `transformer.ViT`,
# `transformer.Attention` (`return_weights=True` also returns the softmax weights; used below).
#
# **Cuboid latents and features.** *"we define learnable cuboid latents l_c ∈ ℝ^{M×128} as random vectors and
# optimize them with the weights of our network jointly. Next, we concatenate [f_g, l_c] and pass it through the
# second ViT block [...] From the output token sequence we discard all tokens at the positions of f_g and the
# remaining tokens form the abstract cuboid features f_c"*:
#
# $$f_c = \mathrm{ViT}_2\big([f_g, l_c]\big)_{N+1 \,\dots\, N+M} \in \mathbb{R}^{M \times D}$$
#
# → `Fine2CoarseNet.latents` (the table l_c; fine2coarse draws it with a larger std in the cpu preset,
# `latent_init_std`, a departure explained in 06) and `Fine2CoarseNet.cuboid_features`.
#
# **Heads.** *"The parameters p_m = [r_m, t_m, s_m, γ_m] are computed by fully connected layers each of which share
# their parameters across all cuboids"*; the paper refers to CAS for the details, so the output maps are
# fine2coarse's choices (`model.CuboidHeads`):
#
# $$r_m = \frac{W_r f_c^m + b_r}{\lVert W_r f_c^m + b_r \rVert}, \quad t_m = 0.5 \tanh(W_t f_c^m + b_t), \quad
#   s_m = s_{floor} + 0.5\,\sigma(W_s f_c^m + b_s), \quad \gamma_m = \sigma\big(\mathrm{MLP}_\gamma(f_c^m)\big)$$
#
# (shapes are normalised into [−0.5, 0.5]³, so t and s cover that cube; the floor s_floor = `min_half_size` keeps
# every cuboid non-degenerate).

# %% tags=["parameters"]
CATEGORY = "chair"                              # which category's checkpoint and test shapes to use
DATA = None                                     # None: the bundled data_samples/shapes
CHECKPOINTS = None                              # None: the shipped data_samples/checkpoints
SHAPE = 0                                       # which test shape to look at

# %%
from fine2coarse import course  # every path through the package, whatever folder the kernel starts in

DATA = course.resolve(DATA, course.shapes_dir())
CHECKPOINTS = course.resolve(CHECKPOINTS, course.checkpoints_dir())

# %%

import numpy as np
import pyvista as pv
import torch
import torch.nn.functional as F

from fine2coarse import vis
from fine2coarse.cuboids import CuboidSet
from fine2coarse.encoder import furthest_point_sampling, gather_points, k_nearest_neighbours
from fine2coarse.geometry import point_cuboid_distance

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

# %%
pl = pv.Plotter(window_size=(520, 420), off_screen=pv.OFF_SCREEN)
vis.add_points(pl, X[0], scalars=labels, cmap="tab10", clim=[0, 9], name="part")
pl.add_text(f"X_S: {X.shape[1]} surface points, coloured by part\n"
            + ", ".join(f"{n} {c}" for n, c in zip(part_names, ("blue", "orange", "green", "red"))), font_size=10)
vis.y_up(pl)
pl.show()

# %% [markdown]
# ## 1. Furthest point sampling: N centres
#
# `furthest_point_sampling(points, N)` starts at one point and adds, N − 1 times, the point furthest from all
# centres chosen so far. In training the first point is random (a different set of centres every epoch, a kind of
# augmentation); in evaluation it is the point furthest from the centroid, so a shape always gets the same centres.
# The *covering radius* (the largest distance from any input point to its nearest centre) falls quickly: FPS spreads
# the centres evenly over the surface, much more evenly than a random subset of the same size.

# %%
N, K = cfg.num_centres, cfg.num_neighbours
idx = furthest_point_sampling(X, N)  # (1, N) indices into X_S
centres = gather_points(X, idx)      # (1, N, 3)
first = ((X[0] - X[0].mean(0)) ** 2).sum(-1).argmax()
assert idx[0, 0] == first, "evaluation mode starts at the point furthest from the centroid"


def covering_radius(chosen):
    """max over points of the distance to the nearest of the first n chosen centres, for n = 1..len(chosen)."""
    d = torch.cdist(X[0], X[0, chosen])             # (P, n)
    return d.cummin(dim=1).values.max(dim=0).values  # (n,)


rng = np.random.default_rng(0)
r_fps = covering_radius(idx[0])
r_rand = np.mean([covering_radius(torch.as_tensor(rng.permutation(X.shape[1])[:N])).numpy() for _ in range(5)], 0)
fig = vis.new_figure(figsize=(6.0, 3.2))
ax = fig.add_subplot()
ax.plot(np.arange(1, N + 1), r_fps.numpy(), label="furthest point sampling")
ax.plot(np.arange(1, N + 1), r_rand, label="random subset (mean of 5)")
ax.set_xlabel("number of centres n")
ax.set_ylabel("covering radius")
ax.set_yscale("log")
ax.set_title("how far is the worst-covered point from its nearest centre?")
ax.legend()
ax.grid(alpha=0.3)
fig

# %%
pl = pv.Plotter(shape=(1, 2), window_size=(900, 400), off_screen=pv.OFF_SCREEN)
pl.subplot(0, 0)
vis.add_points(pl, X[0], color="lightgray", size=3)
vis.add_points(pl, centres[0, :8], color="red", size=12)
pl.add_point_labels(centres[0, :8].numpy().astype(float), [str(i) for i in range(8)], font_size=12,
                    shape_opacity=0.4, always_visible=True)
pl.add_text("the first 8 centres, in FPS order", font_size=10)
vis.y_up(pl)
pl.subplot(0, 1)
vis.add_points(pl, X[0], color="lightgray", size=3)
vis.add_points(pl, centres[0], color="red", size=9)
pl.add_text(f"all N = {N} centres", font_size=10)
vis.y_up(pl)
pl.link_views()
pl.show()

# %% [markdown]
# ## 2. K-nearest-neighbour patches
#
# Each centre takes its K nearest input points (itself included) as a *patch*. The PointNet never sees absolute
# positions inside a patch: it sees the offsets x − c from the patch's centre c, so a patch looks the same wherever
# it lies on the shape (where it lies is added back later by the centre embedding). Patches overlap, and some points
# belong to no patch at all: with N·K = 4096 slots for 2048 points (the paper's numbers) most points are covered,
# with the `cpu` preset's N·K fewer are.

# %%
nbr = k_nearest_neighbours(centres, X, K)                  # (1, N, K) indices into X_S
offsets = gather_points(X, nbr) - centres[:, :, None, :]   # (1, N, K, 3): what the PointNet sees
assert torch.equal(nbr[0, :, 0], idx[0]), "the nearest neighbour of a centre is the centre itself"
membership = torch.zeros(X.shape[1], dtype=torch.long).index_add_(0, nbr[0].reshape(-1), torch.ones(N * K, dtype=torch.long))
radius = offsets[0].norm(dim=-1).max(dim=-1).values         # (N,) patch radius
print(f"{N} patches × K = {K} points = {N * K} slots for {X.shape[1]} points")
print(f"points in no patch: {int((membership == 0).sum())} ({100 * float((membership == 0).double().mean()):.1f} %),"
      f" in 2 or more: {int((membership >= 2).sum())}; patch radius {float(radius.min()):.3f} .. {float(radius.max()):.3f}"
      f" (median {float(radius.median()):.3f}; the shape's diagonal is 1)")

# %%
# Colour each point by the patch of its nearest centre among the patches that contain it; grey: in no patch.
d = torch.cdist(X[0], centres[0])                                    # (P, N)
inside = torch.zeros(X.shape[1], N, dtype=torch.bool)
inside[nbr[0].reshape(-1), torch.arange(N).repeat_interleave(K)] = True
owner = d.masked_fill(~inside, float("inf")).argmin(-1)
palette = np.random.default_rng(1).uniform(0.15, 0.95, (N, 3))
colours = np.where((membership > 0).numpy()[:, None], palette[owner.numpy()], 0.85)

pl = pv.Plotter(window_size=(520, 420), off_screen=pv.OFF_SCREEN)
vis.add_points(pl, X[0], scalars=(colours * 255).astype(np.uint8), rgb=True, size=6, name="patch")
vis.add_points(pl, centres[0], color="black", size=4)
pl.add_text(f"{N} patches of K = {K} (grey: in no patch)", font_size=10)
vis.y_up(pl)
pl.show()

# %%
fig = vis.new_figure(figsize=(9.0, 2.6))
axes = fig.subplots(1, 4, sharex=True, sharey=True)
for ax, n in zip(axes, [0, 1, N // 2, N - 1]):
    o = offsets[0, n].numpy()
    ax.scatter(o[:, 0], o[:, 1], c=o[:, 2], s=12, cmap="viridis")
    ax.scatter([0], [0], marker="+", color="red", s=80)
    ax.set_title(f"patch {n}: offsets x − c", fontsize=9)
    ax.set_aspect("equal")
axes[0].set_ylabel("y (colour: z)")
fig

# %% [markdown]
# ## 3. Local tokens f_l: the patch PointNet
#
# Every offset gets a Fourier embedding [x, sin(2^k πx), cos(2^k πx)] (k < 8: 3 + 6·8 = 51 numbers), a shared MLP,
# and a **max over the K neighbours**, so the token does not depend on the order of the points in a patch. A second
# MLP maps it to width D, and an embedding of the centre's own position is added: the token knows *what* the patch
# looks like and *where* it is. The encoder does all of this in `model.encoder(X)`; we redo it from its pieces to
# see that nothing else happens.

# %%
enc = model.encoder
f_l, enc_centres = enc(X)  # (1, N, D), (1, N, 3)
assert torch.equal(enc_centres, centres), "the encoder chose the same centres"
embedded = enc.embed(offsets)                          # (1, N, K, 51)
h = enc.local_mlp(embedded).max(dim=2).values          # (1, N, hidden): max over the K neighbours
by_hand = enc.global_mlp(h) + enc.centre_embedding(enc.embed(centres))
print(f"offsets {tuple(offsets.shape)} → embedding {tuple(embedded.shape)} → max over K {tuple(h.shape)}"
      f" → f_l {tuple(f_l.shape)}; by hand = encoder: {torch.allclose(by_hand, f_l, atol=1e-6)}")

# %% [markdown]
# ## 4. Global tokens f_g: ViT 1
#
# ViT 1 lets the N shape tokens attend to each other, so each token gathers context from the whole shape. It has no
# positional encoding of its own (the tokens carry their centre embedding) and no class token: N tokens in, N out.
#
# To see *what* changed we colour each centre by the first three principal components of its token (a token's
# colour says nothing absolute; similar colours mean similar tokens), and compare the token similarities grouped
# by the part each centre lies on.

# %%
f_g = model.vit1(f_l)  # (1, N, D)
print(f"ViT 1: {tuple(f_l.shape)} → f_g {tuple(f_g.shape)}")


def pca_rgb(tokens):
    """(T, D) tokens -> (T, 3) colours in [0, 1]: the first three principal components, each scaled to [0, 1]."""
    z = tokens - tokens.mean(0)
    u, s, v = torch.linalg.svd(z.double(), full_matrices=False)
    p = (z.double() @ v[:3].T).numpy()
    return (p - p.min(0)) / np.maximum(p.max(0) - p.min(0), 1e-12)


centre_part = labels[idx[0].numpy()]
pl = pv.Plotter(shape=(1, 2), window_size=(900, 400), off_screen=pv.OFF_SCREEN)
for k, (name, tokens) in enumerate((("f_l (local)", f_l), ("f_g (after ViT 1)", f_g))):
    pl.subplot(0, k)
    vis.add_points(pl, X[0], color="lightgray", size=2)
    vis.add_points(pl, centres[0], scalars=(pca_rgb(tokens[0]) * 255).astype(np.uint8), rgb=True, size=13, name="pca")
    pl.add_text(f"{name}: PCA colours", font_size=10)
    vis.y_up(pl)
pl.link_views()
pl.show()

# %%
order = np.argsort(centre_part, kind="stable")
fig = vis.new_figure(figsize=(9.0, 3.8))
axes = fig.subplots(1, 2)
for ax, (name, tokens) in zip(axes, (("f_l", f_l), ("f_g", f_g))):
    t = F.normalize(tokens[0], dim=-1)[order]
    im = ax.imshow((t @ t.T).numpy(), cmap="RdBu_r", vmin=-1, vmax=1)
    edges = np.flatnonzero(np.diff(centre_part[order])) + 0.5
    for e in edges:
        ax.axhline(e, color="k", lw=0.6)
        ax.axvline(e, color="k", lw=0.6)
    ax.set_title(f"cosine similarity of {name} tokens\n(sorted by part: {', '.join(part_names)})", fontsize=9)
fig.colorbar(im, ax=axes, shrink=0.8)
fig

# %% [markdown]
# ## 5. Cuboid latents l_c and ViT 2
#
# The model holds κ_max learnable vectors l_c (one per possible cuboid, random at the start of training and learnt
# with the weights) and a boolean mask `active`. The M active latents are appended to the N global tokens:
# ViT 2 runs on N + M tokens, and only the last M outputs are kept as the cuboid features f_c. The latent index m
# of a cuboid is fixed: the same latent predicts "its" cuboid on every shape, which is what makes abstractions of
# a collection consistent (and what gives cuboids their colour in every picture).
#
# **Attention from cuboid tokens to shape tokens.** `transformer.Attention` normally computes its weights inside
# `scaled_dot_product_attention`; called with `return_weights=True` it also returns softmax(q·kᵀ/√d), and
# `ViT(tokens, return_weights=True)` returns the weights of every layer. We check that this path gives the same
# output as the normal one.

# %%
def attention_maps(vit, tokens):
    """Run `vit` on tokens (B, T, D) -> (output (B, T, D), [attention weights (B, H, T, T) of every layer])."""
    out, maps = vit(tokens, return_weights=True)
    assert torch.allclose(out, vit(tokens), atol=1e-5), "the weights path differs from the module's output"
    return out, maps


active = model.active_index()                      # (M,) global latent indices
l_c = model.latents[active][None]                  # (1, M, D)
M = l_c.shape[1]
tokens2 = torch.cat([f_g, l_c], 1)                 # (1, N + M, D)
out2, maps = attention_maps(model.vit2, tokens2)
f_c = out2[:, N:]                                  # (1, M, D): discard the tokens at the positions of f_g
pred = model.heads(f_c)
full = model(X)
assert torch.allclose(pred["translation"], full["translation"], atol=1e-5), "by hand = model(X)"
gamma = pred["existence"][0]
print(f"{M} of {model.num_latents} latents active; ViT 2 on {tuple(tokens2.shape)} tokens → f_c {tuple(f_c.shape)};"
      f" {len(maps)} layers of attention {tuple(maps[0].shape)}")
print(f"cuboids with γ > 0.5 on this shape: {int((gamma > 0.5).sum())}")

# %% [markdown]
# Each cuboid token spreads one unit of attention (per head and layer) over the N shape tokens and the M cuboid
# tokens. How much goes to the shape, layer by layer? (With uniform attention it would be N / (N + M).)

# %%
to_shape = torch.stack([w[0, :, N:, :N].sum(-1).mean() for w in maps])  # mean over heads and cuboid tokens
print("attention of cuboid tokens on shape tokens, per layer:", to_shape.numpy().round(3),
      f" (uniform: {N / (N + M):.3f})")

# %% [markdown]
# Now the attention of a few cuboid tokens (those with the largest γ) over the shape tokens, in the last layer of
# ViT 2, averaged over heads: each centre is coloured by the share of the token's shape attention it gets, relative
# to a uniform share 1/N (black 0, red 1 = uniform, yellow 2 or more), and the cuboid of that token is drawn.

# %%
cuboids = CuboidSet(*(pred[k][0].double().numpy() for k in ("rotation", "translation", "half_size", "existence")),
                    active.numpy())
shown = torch.argsort(gamma, descending=True)[:4].tolist()
last = maps[-1][0].mean(0)  # (T, T) averaged over heads
pl = pv.Plotter(shape=(1, len(shown)), window_size=(1200, 320), off_screen=pv.OFF_SCREEN)
for k, m in enumerate(shown):
    pl.subplot(0, k)
    w = last[N + m, :N].numpy()
    vis.add_points(pl, centres[0], scalars=N * w / w.sum(), cmap="inferno", clim=[0, 2], size=11, name=f"attention {m}")
    vis.cuboid_plotter(cuboids.subset([m]), plotter=pl, opacity=0.35,
                       title=f"latent {int(active[m])}: gamma {float(gamma[m]):.2f}")
    vis.y_up(pl)
pl.link_views()
pl.show()

# %% [markdown]
# **Pick a token, a layer and a head.** The same picture for any cuboid token (listed by γ, largest first), any layer
# of ViT 2 and any head (or their mean). Early layers tend to spread attention widely; compare with the last.

# %%
order_by_gamma = torch.argsort(gamma, descending=True).tolist()
token_options = [(f"latent {int(active[m])} (γ {float(gamma[m]):.2f})", m) for m in order_by_gamma]
heads_of = maps[0].shape[1]


def attention_view(token, layer, head):
    w = maps[layer][0].mean(0) if head == "mean" else maps[layer][0, int(head)]
    row = w[N + token, :N].numpy()
    pl = pv.Plotter(window_size=(480, 380), off_screen=True)
    vis.add_points(pl, centres[0], scalars=N * row / row.sum(), cmap="inferno", clim=[0, 2], size=11)
    vis.cuboid_plotter(cuboids.subset([token]), plotter=pl, opacity=0.35,
                       title=f"latent {int(active[token])}, layer {layer}, head {head}")
    share = float(row.sum())
    return pl, f"<p>share of this token's attention on the N shape tokens: <b>{share:.2f}</b> (uniform {N / (N + M):.2f})</p>"


attention_panel = vis.slider_panel(attention_view, token=vis.dropdown("cuboid token", token_options, order_by_gamma[0]),
                                   layer=vis.int_slider("layer of ViT 2", 0, len(maps) - 1, len(maps) - 1),
                                   head=vis.dropdown("head", ["mean"] + [str(h) for h in range(heads_of)], "mean"),
                                   title="Attention of a cuboid token on the shape tokens")
attention_panel

# %%
probe = vis.slider_panel(attention_view, token=vis.dropdown("cuboid token", token_options, order_by_gamma[0]),
                         layer=vis.int_slider("layer", 0, len(maps) - 1, len(maps) - 1),
                         head=vis.dropdown("head", ["mean"] + [str(h) for h in range(heads_of)], "mean"))
before = probe.pngs[0]
probe.set(layer=0)
assert probe.pngs[0] != before, "another layer shows other attention"

# %% [markdown]
# Attention need not be local: after ViT 1 every shape token carries context from the whole shape, so a cuboid
# token can learn where its cuboid goes from tokens anywhere on the shape (and several cuboid tokens may read the
# same few tokens). Does a cuboid token look at the part its cuboid covers? For every cuboid with γ > 0.5 we compare
# the attention-weighted mean distance of the centres to its cuboid with the plain mean distance (ratio < 1: its
# attention prefers centres near its own cuboid; about 1: it does not).

# %%
exists = torch.nonzero(gamma > 0.5).squeeze(-1)
if len(exists) == 0:
    exists = torch.argsort(gamma, descending=True)[:1]
dist = point_cuboid_distance(centres, pred["rotation"], pred["translation"], pred["half_size"], solid=True)[0]  # (N, M)
for layer, w in enumerate(maps):
    a = w[0].mean(0)[N + exists, :N]                       # (E, N) attention of existing cuboids on shape tokens
    a = a / a.sum(-1, keepdim=True)                        # as a distribution over the N shape tokens
    weighted = (a * dist[:, exists].T).sum(-1)             # (E,)
    plain = dist[:, exists].mean(0)
    ratio = (weighted / plain.clamp_min(1e-9)).numpy()
    print(f"ViT 2 layer {layer}: weighted / plain distance, median over {len(exists)} cuboids = {np.median(ratio):.2f}")
if not TRAINED:
    print("(untrained weights: expect ratios near 1)")

# %% [markdown]
# ## 6. The heads: f_c → r, t, s, γ
#
# Four small fully connected heads are shared by all cuboids: a unit quaternion r (normalised), a translation
# t = 0.5·tanh(·) inside the unit cube, half sizes s = s_min + 0.5·sigmoid(·) (never below the floor
# `cfg.min_half_size`), and the existence probability γ = sigmoid(·).

# %%
vis.cuboid_plotter(cuboids.existing(), points=X[0], point_size=2, opacity=0.6,
                   title=f"{len(cuboids.existing())} cuboids with gamma > 0.5 (unmerged)").show()

# %%
fig = vis.new_figure(figsize=(7.0, 2.6))
ax = fig.add_subplot()
ax.bar(np.arange(M), gamma.numpy(), color=np.where(gamma.numpy() > 0.5, "tab:blue", "lightgray"))
ax.axhline(0.5, color="k", lw=0.6, ls="--")
ax.set_xticks(np.arange(M)[:: max(1, M // 16)], active.numpy()[:: max(1, M // 16)])
ax.set_xlabel("global latent index m")
ax.set_ylabel("γ_m")
ax.set_title("existence probability of every active latent on this shape")
fig

# %% [markdown]
# ## Departures from the paper
#
# The readings of the network's code where the paper gives no value (the DECISION notes of `config.py`,
# `model.py` and `transformer.py`):
#
# - **The patch PointNet**: "the paper only says 'a small PointNet'; 3DILG uses 256 hidden channels."
# - **Attention heads**: "the paper gives no head count; 4 heads of width 32 divide the width 128 exactly."
# - **The cuboid latents**: "the paper's latents are 'random vectors'; their scale is not given" (`latent_init_std`;
#   the cpu preset's larger value is explained in 06).
# - **The output ranges**: "shapes are normalised to unit bounding-box diagonal and centred, so they fit in
#   [-0.5, 0.5]^3. Translations t = TRANSLATION_RANGE * tanh(.) cover that cube; half-sizes s = floor +
#   HALF_SIZE_RANGE * sigmoid(.) reach a half-extent of 0.5"; "the half-size head starts at s ~ 0.1".
# - **The half-size floor**: "the paper's head (from CAS) uses a bare sigmoid; we add this floor to every half-size
#   so that no cuboid degenerates to zero area or volume".
# - **No dropout**: "no dropout and no drop-path. The paper gives none; our training sets are small and short."

# %% [markdown]
# ## Summary
#
# - The encoder picks N centres by furthest point sampling (deterministic in evaluation), takes the K nearest
#   neighbours of each as a patch, and a PointNet (Fourier embedding, shared MLP, max over K) plus a centre
#   embedding turns each patch into a local token: f_l (B, N, D).
# - ViT 1 mixes the N shape tokens into global tokens f_g; ViT 2 runs on [f_g, l_c] (N + M tokens) and keeps the
#   last M outputs as f_c. The learnt latents l_c give every cuboid a fixed identity m across shapes.
# - The attention of a cuboid token on the shape tokens is read with `return_weights=True`; ViT blocks have no
#   positional encoding, so the order of tokens does not matter.
# - Shared heads read r, t, s and γ off each cuboid feature f_c^m.
#
# Next: `05b_tokens_and_pruning` counts the tokens and parameters of every block, switches the architecture to the
# paper's two ablations, and prunes cuboid tokens.
#
# ## Exercises
#
# 1. **★★ Patch coverage.** For the paper's N = 128, K = 32 on 2048 points and the `cpu` preset's N = 64, K = 16 on
#    1024 points, what fraction of the input points lies in no patch? Which K would the `cpu` preset need to cover
#    99 % of the points?
# 2. **★ Order does not matter.** Shuffle the order of the input points: are the cuboids the same? Now permute the
#    cuboid latents (the rows of `model.latents`): how do the outputs change? Explain both with what you saw above.
#
# Solutions: `notebooks/solutions/05_architecture_solutions.py` (exercises 1 and 2).
