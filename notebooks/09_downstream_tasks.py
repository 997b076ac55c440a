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
# # 09 · Downstream tasks: co-segmentation, clustering, retrieval and partial symmetry
#
# **What you will understand.** Why a cuboid abstraction whose global cuboid index is *consistent* across a
# collection is useful beyond reconstruction: it transfers part labels from a few annotated shapes to new ones
# (co-segmentation), it gives every shape a fixed-length vector to cluster and search a collection by structure,
# and it cuts a shape into parts whose pairwise registration reveals partial symmetries (the four legs of a chair,
# the two wings of a plane).
#
# **What it builds on.** 02 (cuboids, `points_inside`, `point_cuboid_distance`, oriented bounding boxes),
# 03 (the procedural collections and their part labels and sub-types), 06 (a trained checkpoint), 07 (merging and
# the ancestor bit masks), 08 (how we measure).
#
# **Paper.** Sections *Shape Co-Segmentation* (Table "co_seg": mAcc and mIoU), *Shape Clustering and Retrieval*
# (the feature γ·[r, t, s], k-means with k = 5, Euclidean neighbours) and *Partial Symmetry Detection* (X_m, ICP,
# Δ_ij < θ_sym, connected components).
#
# We first run every task on a **reference abstraction** that follows the parts exactly (one box per part piece,
# built from the generators' labels, no network): it shows what each task gives when the abstraction is perfect.
# Then we run them on the **network's** abstraction from the shipped checkpoints.
#
# **Runtime** (measured on 2 CPU cores shared with other work, one torch thread: `docs/results/course_times.json`):
# learner mode 22 to 44 s, fast mode (`F2C_FAST=1`) 22 to 42 s.

# %% tags=["parameters"]
import os

FAST = os.environ.get("F2C_FAST", "0") == "1"   # tests set F2C_FAST=1: smaller collections
DATA = None                                     # None: the bundled data_samples/shapes
CHECKPOINTS = None                              # None: the shipped data_samples/checkpoints
N_SHAPES = 9 if FAST else 24                    # procedural shapes per collection in the reference part
POINTS = 16384                                  # surface points X_S per shape for symmetry detection

# %%
from fine2coarse import course  # every path through the package, whatever folder the kernel starts in

DATA = course.resolve(DATA, course.shapes_dir())
CHECKPOINTS = course.resolve(CHECKPOINTS, course.checkpoints_dir())

# %%

import numpy as np

from fine2coarse import vis
from fine2coarse.config import Config
from fine2coarse.data.generators import generate_shape
from fine2coarse.downstream import clustering, cosegmentation, pictures, retrieval, symmetry

cfg = Config()
print(f"θ_sym {cfg.symmetry_threshold_for('chair')} (tables {cfg.symmetry_threshold_for('table')}), "
      f"read on bounding-box diagonal {cfg.symmetry_frame_scale}; ε_size {cfg.eps_size}")

# %% [markdown]
# ## The reference abstraction: one box per part piece
#
# The generators label every face with its part (chair: back, seat, leg, arm). A label can cover several pieces —
# the four legs all say "leg" — so `part_boxes` splits each label into connected pieces and fits an oriented
# bounding box to each. `rank_index` then numbers the boxes like a consistent network would: the same part in the
# same place gets the same global index on every shape.

# %%
def reference(category, index, num_points=POINTS):
    """Surface points, labels, part names, box names and the consistent box set of one procedural shape."""
    return course.reference_abstraction(category, index, num_points)


def first(category, want):
    """The index of the first procedural shape whose generator parameters satisfy `want`."""
    return next(i for i in range(60) if want(generate_shape(category, 0, i)))


# A four-legged chair whose legs are separate pieces (no stretchers) and whose back is not a plain slab.
chair = reference("chair", first("chair", lambda sh: sh.subtype == "four_legs" and not sh.params.get("stretchers")
                                 and sh.params["back_style"] != "solid"))
print(chair["subtype"], list(zip(chair["cuboids"].index.tolist(), chair["names"])))
pictures.segmentation_view(chair["points"], chair["labels"], chair["part_names"], title="chair 0, labels").show()

# %% [markdown]
# ## Partial symmetry detection
#
# The paper: *"We do so by sampling a surface point cloud X_S of each shape and extract points X_m ⊆ X_S enclosed by
# each cuboid C_m. To ensure that each cuboid encloses its corresponding surface points we add a small epsilon
# ε_size to their size. Next, we register pairs of point clouds X_i, X_j on top of each other using the iterative
# closest points algorithm to compute a symmetry matrix M^sym. We mark M^sym_ij as symmetric if the Chamfer distance
# Δ_ij after the registration is below a merge threshold Δ_ij < θ_sym. Finally, we extract symmetry groups by
# computing connected components of the symmetry matrix M^sym."* With θ_sym = 5e-4 (1e-3 for tables):
#
# $$ X_m = \{x \in X_S : x \in C_m^{+\varepsilon}\}, \qquad
#    M^{sym}_{ij} = \big[\Delta_{ij} < \theta_{sym}\big], \qquad \text{groups} = \text{connected components of } M^{sym} $$
#
# → `downstream.symmetry.detect_symmetries(points, cuboids, θ_sym, ε_size, frame_scale)`; X_m is
# `symmetry.part_point_sets`, the registration `symmetry.register` (ICP from several starts, each step
# `symmetry.best_orthogonal_transform`), the groups `symmetry.symmetry_groups` (connected components, scipy).
#
# **Where fine2coarse departs from or adds to the paper** (each is stated and measured in `symmetry.py`):
# 1. *Reflections.* The paper's ICP (Besl & McKay) registers by rigid motions; a left wing is the *mirror* image of a
#    right wing, which no rotation maps onto it. fine2coarse's ICP allows every orthogonal map (det A = ±1).
# 2. *Scale of θ_sym.* The paper does not say on which scale 5e-4 is read; fine2coarse reads it on shapes of
#    bounding-box diagonal 2 (`symmetry_frame_scale`).
# 3. *Sampling floor.* Δ of two samplings of the same surface is not 0; fine2coarse subtracts each part's own floor
#    (below), so θ_sym does not depend on the number of points.
#
# For every kept cuboid C_m take the surface points it encloses, X_m ⊆ X_S (cuboid enlarged by ε_size). Register
# every pair X_i → X_j by ICP over **orthogonal** maps x ↦ A x + b, det A = ±1 (reflections allowed, so a left wing
# can land on a right wing). Each ICP step solves the orthogonal Procrustes problem
#
# $$ H = \sum_p (x_p - \bar x)(y_p - \bar y)^\top = U S V^\top, \qquad A = V U^\top, \qquad b = \bar y - A \bar x $$
#
# without forcing det A = +1, and starts from the 8 axis reflections diag(±1, ±1, ±1), their quarter turns and the
# maps of one cuboid's axes onto the other's. The pair is symmetric when the Chamfer distance after registration
#
# $$ \Delta_{ij} = \tfrac{1}{|X_i|}\sum_{x} \min_y \|x-y\|^2 + \tfrac{1}{|X_j|}\sum_{y} \min_x \|x-y\|^2 < \theta_{sym}, $$
#
# and the symmetry groups are the connected components of that graph. The paper does not say on which scale
# θ_sym = 5e-4 is read; we read it on shapes of bounding-box diagonal 2 (see `symmetry.py` for the evidence).
#
# Δ of *point samples* never reaches 0: two samplings of the same surface with ρ points per unit area are about
# 2 / (πρ) apart. We estimate each part's own floor S_m from two random halves of X_m and test the excess
# Δ*_ij = Δ_ij − (S_i + S_j)/4 < θ_sym, so θ_sym means the same for 4096 as for 65536 points.

# %%
res = symmetry.detect_symmetries(chair["points"], chair["cuboids"], cfg.symmetry_threshold_for("chair"),
                                 cfg.eps_size, cfg.symmetry_frame_scale)
print("groups:", [[chair["names"][m] for m in g] for g in res.groups])
np.set_printoptions(precision=5, suppress=True, linewidth=140)
print("Δ after ICP (diagonal-2 frame):\n", res.chamfer)
print("Δ* = Δ minus the sampling floor:\n", res.excess)
pictures.symmetry_view(res).show()

# %% [markdown]
# **θ_sym, live.** The registered distances do not depend on θ_sym; only the test Δ*_ij < θ_sym does. Move θ_sym
# (log scale) and watch the groups form and split: at 1e-5 hardly any pair is symmetric, at 1e-2 parts of different
# shapes join.

# %%
def symmetry_at(log10_theta):
    theta = 10.0 ** log10_theta
    symmetric = (res.chamfer if res.excess is None else res.excess) < theta
    np.fill_diagonal(symmetric, True)
    groups = symmetry.symmetry_groups(symmetric)
    view = symmetry.SymmetryResult(res.cuboids, res.part_points, res.chamfer, symmetric, groups, theta,
                                   res.frame_scale, res.registrations, res.excess, res.floors)
    names = [[chair["names"][m] for m in g] for g in groups if len(g) > 1]
    return pictures.symmetry_view(view), f"<p>θ_sym = {theta:.1e}: symmetric groups {names}</p>"


theta_panel = vis.slider_panel(symmetry_at, log10_theta=vis.float_slider(
    "log10 θ_sym", -5.0, -2.0, float(np.log10(cfg.symmetry_threshold_for("chair"))), step=0.1),
    title="partial symmetry of the reference chair")
theta_panel

# %%
probe = vis.slider_panel(symmetry_at, log10_theta=vis.float_slider("log10 θ_sym", -5.0, -2.0, -5.0, step=0.1))
few = probe.result[1]
probe.set(log10_theta=-2.0)
assert probe.result[1] != few, "a larger θ_sym groups more parts"

# %%
plane = reference("airplane", first("airplane", lambda sh: sh.subtype == "airliner"))
res_plane = symmetry.detect_symmetries(plane["points"], plane["cuboids"], cfg.symmetry_threshold_for("airplane"),
                                       cfg.eps_size, cfg.symmetry_frame_scale)
print(plane["subtype"], "groups:", [[plane["names"][m] for m in g] for g in res_plane.groups])
w = [m for m, n in enumerate(plane["names"]) if n == "wing"]
reg = res_plane.registrations[tuple(sorted(w))]
print(f"wing -> wing: Δ = {reg.chamfer:.2e}, det A = {np.linalg.det(reg.A):+.0f} (a reflection: {reg.reflection})")
pictures.symmetry_view(res_plane).show()

# %% [markdown]
# ## Co-segmentation by index voting
#
# The paper: *"To obtain a semantic mapping from class labels to primitive indices, we use all annotated shapes from
# the training set and assign each primitive to a label via a voting scheme. Next, we propagate the primitive class
# labels to point clouds of the test set via nearest neighbor and evaluate the segmentation quality."* It gives no
# formula; fine2coarse's reading (`downstream.cosegmentation.cosegment`): every labelled point x of every *training*
# shape votes for the label of its nearest cuboid's key k(x) (the global index; after merging, the ancestor code),
#
# $$ \mathrm{label}(k) = \arg\max_l \ \big|\{x \in X^{train} : k(x) = k,\ \mathrm{label}(x) = l\}\big|, \qquad
#    \hat{\ell}(y) = \mathrm{label}\big(k(y)\big) \ \text{for a test point } y, $$
#
# and per shape, for every part l of the category, Acc_l = |P_l ∩ G_l| / |G_l| and IoU_l = |P_l ∩ G_l| / |P_l ∪ G_l|
# (P_l predicted, G_l ground-truth points of part l; IoU_l = 1 when a part is in neither: the PointNet convention);
# mAcc and mIoU are the means over parts, then over shapes. A consistent abstraction scores high; the same boxes
# with their indices shuffled per shape do not.

# %%
def labelled(shapes, shuffle=None):
    rng = np.random.default_rng(shuffle)
    out = []
    for s in shapes:
        cub = s["cuboids"].subset(np.arange(len(s["cuboids"])))
        if shuffle is not None:
            cub.index = rng.permutation(cub.index)
        cub.ancestors = [1 << int(i) for i in cub.index]
        out.append(cosegmentation.LabelledShape(s["points"], s["labels"], s["part_names"], cub, cub.source))
    return out


chairs = [reference("chair", i, num_points=3000) for i in range(N_SHAPES)]
n_train = int(0.8 * len(chairs))
scores, mapping = cosegmentation.cosegment(labelled(chairs[:n_train]), labelled(chairs[n_train:]))
shuffled, _ = cosegmentation.cosegment(labelled(chairs[:n_train], 1), labelled(chairs[n_train:], 2))
print(f"consistent boxes: mAcc {scores['mAcc']:.3f}  mIoU {scores['mIoU']:.3f}")
print(f"shuffled indices: mAcc {shuffled['mAcc']:.3f}  mIoU {shuffled['mIoU']:.3f}")
print("index -> part:", mapping.to_dict())

# %%
test = labelled(chairs[n_train:])[0]
pred = mapping.predict(test.points, test.cuboids)
pictures.segmentation_view(test.points, pred, mapping.part_names, title="transferred labels").show()

# %% [markdown]
# ## Clustering and retrieval
#
# The feature of a shape is f = [γ_1 [r_1, t_1, s_1], …, γ_G [r_G, t_G, s_G]] over the G global cuboid slots (a
# slot without a cuboid is zero), with the parameters as the abstraction gives them (only q ≡ −q is fixed by
# w ≥ 0; exercise 3 looks at the 24 rotations that map a box onto itself). k-means groups the
# vectors; retrieval ranks shapes by Euclidean distance. The generators know each shape's sub-type, so we can
# measure *purity* (share of shapes in their cluster's majority sub-type), the adjusted Rand index and
# precision@k.

# %%
planes = [reference("airplane", i, num_points=2000) for i in range(N_SHAPES)]
sets = [p["cuboids"] for p in planes]
subtypes = [p["subtype"] for p in planes]
for k in (3, 5):
    c = clustering.cluster_shapes(sets, k=k, subtypes=subtypes)
    print(f"k={k}: purity {c.purity:.3f}  adjusted Rand {c.adjusted_rand:.3f}  NMI {c.nmi:.3f}")
two = [i for i, t in enumerate(subtypes) if t in ("airliner", "fighter")]
c2 = clustering.cluster_shapes([sets[i] for i in two], k=2, subtypes=[subtypes[i] for i in two])
print(f"airliner vs fighter, k=2: purity {c2.purity:.3f}  adjusted Rand {c2.adjusted_rand:.3f}")
r = retrieval.retrieve(sets, k=3, subtypes=subtypes)
print(f"precision@3 {r.precision:.3f} (random ranking {r.chance:.3f})")

# %% [markdown]
# **k, live.** The paper clusters with k = 5. Move k and watch the clusters and their purity (computed from the
# generators' sub-types, which k-means never sees).

# %%
def clusters_at(k):
    c = clustering.cluster_shapes(sets, k=k, subtypes=subtypes)
    grid_view = pictures.cluster_grid(sets, c.clusters, per_cluster=3,
                                      titles=[f"cluster {j}: " + "/".join(sorted({subtypes[i] for i in m}))
                                              for j, m in enumerate(c.members())])
    return grid_view, f"<p>k = {k}: purity {c.purity:.3f}, adjusted Rand {c.adjusted_rand:.3f}</p>"


k_panel = vis.slider_panel(clusters_at, k=vis.int_slider("k (clusters)", 2, 6, 3), title="k-means on the cuboid features")
k_panel

# %%
probe = vis.slider_panel(clusters_at, k=vis.int_slider("k", 2, 6, 2))
two_clusters = probe.pngs[0]
probe.set(k=5)
assert probe.pngs[0] != two_clusters

# %%
pictures.retrieval_rows(sets, r.queries[:3], r.neighbours[:3], labels=subtypes).show()

# %% [markdown]
# ## The network's abstraction
#
# Now the same four tasks on what the trained network predicts for the bundled collections, exactly as the
# command-line tools do it (`fine2coarse cosegment / cluster / retrieve / symmetry`). Co-segmentation uses the
# merged abstraction and the ancestor codes; clustering and retrieval the unmerged prediction with its soft γ.

# %%
from fine2coarse.downstream.collection import predict_dataset


def shipped(category):
    """(checkpoint, dataset) of a category's fine-to-coarse checkpoint, or None."""
    return course.shipped(category, CHECKPOINTS, DATA)


network = {}
for category in ("chair", "airplane", "table"):
    found = shipped(category)
    if found is None:
        print(f"{category}: no shipped checkpoint under {CHECKPOINTS} (make checkpoints) — skipped")
        continue
    ckpt, data = found
    train_pred, mcfg, _ = predict_dataset(ckpt, data, split="train", progress=False)
    test_pred, _, _ = predict_dataset(ckpt, data, split="test", progress=False)

    def as_labelled(pred):
        return [cosegmentation.LabelledShape(s.arrays["surface_points"], s.arrays["surface_labels"],
                                             s.arrays["part_names"], s.merged, s.source) for s in pred.shapes]

    co, _ = cosegmentation.cosegment(as_labelled(train_pred), as_labelled(test_pred), key="ancestors")
    every = predict_dataset(ckpt, data, progress=False)[0].shapes  # all shapes, in manifest order (as the CLI)
    k = min(5, len(every))
    cl = clustering.cluster_shapes([s.active for s in every], k=k, subtypes=[s.subtype for s in every])
    rt = retrieval.retrieve([s.active for s in every], k=3, subtypes=[s.subtype for s in every])
    network[category] = dict(test=test_pred, cfg=mcfg, every=every, clusters=cl, co=co)
    print(f"{category:9s} mAcc {co['mAcc']:.3f} mIoU {co['mIoU']:.3f} | k={k} purity {cl.purity:.3f} "
          f"ARI {cl.adjusted_rand:.3f} | precision@3 {rt.precision:.3f} (random {rt.chance:.3f})")

# %% [markdown]
# ### The paper's co-segmentation table beside ours
#
# The paper's Table "co_seg" (ShapeNet test sets; 4 parts for planes and chairs, 2 for tables):
#
# | | mAcc plane | mAcc chair | mAcc table | mIoU plane | mIoU chair | mIoU table |
# |---|---|---|---|---|---|---|
# | HCA | 61.0 | 63.3 | 52.2 | 41.4 | 48.4 | 36.3 |
# | CAS | 84.5 | 91.3 | 92.6 | 74.9 | 84.8 | 85.9 |
# | DPF_PPM | 78.9 | 83.4 | 86.6 | 62.9 | 74.7 | 76.5 |
# | Ours | 85.5 | 82.0 | 93.6 | 66.3 | 73.7 | 87.1 |
#
# Ours, computed above from the shipped cpu-preset checkpoints (pre-trained on the procedural variety corpus) on the
# bundled procedural collections (32 training shapes vote, 8 test shapes are scored; the procedural parts are the
# generators' labels, not ShapeNet's annotations):

# %%
PAPER_COSEG = {"airplane": (85.5, 66.3), "chair": (82.0, 73.7), "table": (93.6, 87.1)}
print(f"{'':28s}" + "".join(f"{'mAcc ' + c:>14s}" for c in PAPER_COSEG) + "".join(f"{'mIoU ' + c:>14s}" for c in PAPER_COSEG))
print(f"{'paper, Ours':28s}" + "".join(f"{PAPER_COSEG[c][0]:14.1f}" for c in PAPER_COSEG)
      + "".join(f"{PAPER_COSEG[c][1]:14.1f}" for c in PAPER_COSEG))
mine = {c: network[c]["co"] for c in PAPER_COSEG if c in network}
print(f"{'fine2coarse (cpu preset)':28s}" + "".join(f"{100 * mine[c]['mAcc']:14.1f}" if c in mine else f"{'-':>14s}"
                                                    for c in PAPER_COSEG)
      + "".join(f"{100 * mine[c]['mIoU']:14.1f}" if c in mine else f"{'-':>14s}" for c in PAPER_COSEG))

# %% [markdown]
# **The surplus cuboids and consistency.** The abstractions above discard, by default, the cuboids that cover < 1 % of
# a shape's surface (notebook 07; a departure from the paper). The shipped chairs keep κ_min = 8 cuboids, and on
# about half of the chairs one to three of them are specks (about one per training chair on average), and which latents
# end as specks varies from chair to chair (of the 32 training chairs: none in 17, latents 12, 13 and 20 in 6,
# latents 24 and 28 in 5, latents 4 and 13 in 2, latent 13 or 28 alone in one each); with them kept, a training
# chair carries keys (ancestor codes) that the test chairs do not share for the same part. The same chair collection with the surplus
# kept (`keep_surplus=True`, `--keep-surplus` on the command line):

# %%
if "chair" in network:
    ckpt, data = shipped("chair")
    kept_train = predict_dataset(ckpt, data, split="train", progress=False, keep_surplus=True)[0]
    kept_test = predict_dataset(ckpt, data, split="test", progress=False, keep_surplus=True)[0]
    co_kept, _ = cosegmentation.cosegment(as_labelled(kept_train), as_labelled(kept_test), key="ancestors")
    co_default = network["chair"]["co"]
    print(f"chair co-segmentation mAcc / mIoU: surplus discarded {co_default['mAcc']:.3f} / {co_default['mIoU']:.3f}, "
          f"surplus kept {co_kept['mAcc']:.3f} / {co_kept['mIoU']:.3f}")
    assert co_default["mIoU"] >= co_kept["mIoU"] - 1e-3, "discarding the specks does not make the chairs less consistent"

# %% [markdown]
# Expected: 0.932 / 0.905 with the surplus discarded and the same to three decimals with it kept (also `fine2coarse
# cosegment --checkpoint data_samples/checkpoints/chair.pt --data data_samples/shapes [--keep-surplus]`): the
# shipped chair network's specks are the same few latents in the chairs that have them. A network whose specks
# fall on different latents from chair to chair loses most on the arms, the part fewest chairs have: a speck in a
# training chair carries an ancestor code no test chair has. Tables, humans and planes do not change at all (to
# three decimals): their specks are fewer (none on the humans and the planes) or land on the same part.

# %%
for category, net in network.items():
    shape = net["test"].shapes[0]
    res_net = symmetry.detect_symmetries(shape.arrays["surface_points"], shape.merged,
                                         net["cfg"].symmetry_threshold_for(category), net["cfg"].eps_size,
                                         net["cfg"].symmetry_frame_scale)
    print(category, shape.source, f"{len(shape.merged)} cuboids, groups {res_net.groups}")
    pictures.symmetry_view(res_net).show()
    pictures.cluster_grid([s.merged for s in net["every"]], net["clusters"].clusters, per_cluster=2).show()

# %% [markdown]
# ## Implement it
#
# **★★ The co-segmentation vote.** Write `my_vote(train, part_names)`: `train` is a list of
# `cosegmentation.LabelledShape` (`.points` (N, 3), `.labels` (N,) ids into `part_names`, −1 = unlabelled,
# `.cuboids` a CuboidSet with global indices `.cuboids.index`). Every labelled point votes for its label at the
# global index of its nearest cuboid (`cosegmentation.nearest_cuboid(points, cuboids)` gives each point's cuboid
# position); return {global index: the label with most votes}, ties to the smaller label id, only indices that got
# a vote. The checker compares it with `cosegmentation.vote_index_labels(train, part_names).label_of_key` on random
# labelled shapes (`course.random_labelled_shapes`: random labels make close votes, so ties matter) and prints the
# keys that differ.

# %%
def my_vote(train, part_names):
    raise NotImplementedError  # your code: {global index: label id}


# %%
from fine2coarse.course import check_exercise, random_labelled_shapes

rng = np.random.default_rng(9)
vote_cases = [(random_labelled_shapes(rng, n), ["seat", "back", "leg"]) for n in (1, 3, 6)]
check_exercise(my_vote, lambda train, names: cosegmentation.vote_index_labels(train, names).label_of_key, vote_cases,
               name="my_vote")

# %% [markdown]
# ## Departures from the paper
#
# The readings of this lesson's code where the paper is vague (the DECISION notes of `fine2coarse.downstream` and
# `fine2coarse.config`):
#
# - **Δ of the symmetry test is squared and summed over both directions** (PyTorch3D's `chamfer_distance`
#   default), Δ = mean_X min_Y |x − y|² + mean_Y min_X |x − y|², whereas the CD of notebook 08 (the evaluation) is
#   unsquared and averaged over the two directions. θ_sym refers to the squared one.
# - **The scale of θ_sym**: "Delta is measured on the shape scaled to bounding-box diagonal `frame_scale` = 2
#   (`config.symmetry_frame_scale`): our unit-diagonal frame times 2, about the [-1, 1] frame of 3DILG".
# - **The sampling floor**: "the symmetry test compares theta_sym with the excess over the floor,
#   Delta*_ij = Delta_ij - (S_i + S_j) / 4" (`floor_correction=False` applies θ_sym to the raw Δ, as the paper's
#   text reads).
# - **Reflections**: the ICP registers by every orthogonal map (det A = ±1); the paper's ICP (Besl & McKay) by
#   rigid motions.
# - **ICP cost**: "each X_m is subsampled to at most `max_points` (fixed seed) to bound the cost".
# - **The vote**: the paper gives no formula; every labelled training point votes for its nearest cuboid's key,
#   each key takes the majority label (ties: the smaller label id).
# - **Nearest cuboid**: "the smallest solid distance (0 inside the cuboid), ties among the cuboids that contain
#   the point broken by the smallest distance to the cuboid's surface".
# - **Unseen keys**: "an ancestor code that no training shape produced takes the label with most votes summed over
#   its member indices [...] and a key with no votes at all takes the category's most frequent label."
# - **Clustering on the unmerged predictions**: "only there is gamma a probability and every slot a single
#   latent"; a slot the shape has no cuboid for is all zeros, and the feature uses the parameters "as predicted,
#   as the paper does, with only the sign fixed (w >= 0)" (`canonical=True` rewrites every cuboid in the form
#   whose rotation is closest to the identity). The figure caption's [r, t, s, γ] is `append_existence=True`.

# %% [markdown]
# ## Summary
#
# - A consistent global cuboid index turns the abstraction into a shared coordinate system of parts: one vote per
#   index transfers part labels (co-segmentation), and the per-slot parameters make a fixed-length vector for
#   k-means and nearest-neighbour search.
# - Partial symmetry needs no learning beyond the abstraction: the cuboids cut the surface into parts, ICP with
#   reflections registers every pair, and θ_sym on the squared Chamfer distance decides — on a scale that must be
#   stated (here: bounding-box diagonal 2) and with enough points that the sampling floor stays below θ_sym.
# - Every number depends on how consistent the network's indices are; the reference boxes show the ceiling.
#
# ## Exercises
#
# 1. ★ Read θ_sym on the unit-diagonal frame instead (`frame_scale=1`) for the chair above. Which parts become
#    "symmetric" that are not, and why does the scale matter for an absolute threshold?
# 2. ★★ Δ has a sampling floor: sample one leg's box twice with n points each and measure Δ for n = 128 … 4096.
#    Compare with 2A / (πn) (A the box's area). How many points does a table top need for θ_sym = 1e-3?
# 3. ★★★ A box has 24 equivalent (rotation, half size) descriptions. Cluster the reference chairs and airplanes with
#    `canonical=True` (each cuboid rewritten with the rotation closest to the identity). Which category gains,
#    which loses, and why?
#
# Solutions: `notebooks/solutions/09_downstream_tasks_solutions.py`.
