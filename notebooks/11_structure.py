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
# # 11 · Structure: what IoU misses, and re-seating a cuboid
#
# **What you will understand.** Why a cuboid floating beside a table, or a leg no cuboid covers, barely moves IoU
# and CD; three measures that do see it (the F-score at a distance τ, stray cuboids, the uncovered share of the
# surface); why gradient steps on the training losses cannot move a cuboid from where it is useless to where it is
# needed; how refinement's *structure moves* re-seat it; and what the one network for every category
# (`any.pt`) makes of a shape it never saw a category of: a lamp and a mug.
#
# **What it builds on.** 04 (L_surf, L_vol: Eq. 1 and Eq. 3), 07 (merging), 08 (CD, IoU, the evaluation table) and
# 10 (real furniture, `--refine`).
#
# **Paper.** *Structured Shape Reconstruction* (CD, IoU, Num). Everything else here is beyond the paper: it
# evaluates with IoU and CD only and has no test-time refinement.
#
# **Runtime** (measured on 2 CPU cores shared with other work, one torch thread: `docs/results/course_times.json`):
# learner mode 67 to 109 s, fast mode (`F2C_FAST=1`) 24 to 54 s.

# %% tags=["parameters"]
import os

FAST = os.environ.get("F2C_FAST", "0") == "1"  # tests set F2C_FAST=1: fewer refinement steps and shapes
CATEGORY = "table"                              # the real shape of sections 1-4 and its shipped network
SHAPE = "kaykit_table_medium"                   # a real test table whose network abstraction has a stray cuboid
STEPS = 100 if FAST else 200                    # refinement steps (the command's default is 200)
CHECKPOINTS = None                              # None: the shipped data_samples/checkpoints

# %%
import numpy as np
import torch  # noqa: F401 - the exercises below use it
from IPython.display import HTML, display

from fine2coarse import course, metrics, refine, vis
from fine2coarse.abstraction import abstract_batch
from fine2coarse.checkpoints import load_model
from fine2coarse.cuboids import CuboidSet
from fine2coarse.data.dataset import PreparedDataset
from fine2coarse.vis.abstraction import abstraction_plotter

CHECKPOINTS = course.resolve(CHECKPOINTS, course.checkpoints_dir())
WORK = course.outputs_dir("11_structure")
real = PreparedDataset(course.samples_dir() / "real")
model, cfg, meta = load_model(CHECKPOINTS / f"{CATEGORY}.pt")


def load_real(name, category=CATEGORY):
    rec = next(r for r in real.records(None, category) if r["source"].endswith(f"/{name}.obj"))
    return {**real.load(rec), "source": rec["source"], "category": category, "split": rec["split"]}


def scores(cs, shape):
    """IoU (128³ grid), CD and the three structure measures of one abstraction."""
    out = {"Num": len(cs), "IoU %": 100 * metrics.cuboid_iou(cs, metrics.ground_truth_occupancy(shape)),
           "CD": metrics.cuboid_chamfer(cs, shape["surface_points"])}
    s = metrics.structure_metrics(cs, shape["surface_points"])
    return {**out, "F-score": s["fscore"], "stray": s["stray"], "uncovered %": 100 * s["uncovered"]}


def table(rows):
    """rows: {label: scores(...)} as an HTML table."""
    cols = list(next(iter(rows.values())))
    fmt = {"Num": "{:d}", "IoU %": "{:.1f}", "CD": "{:.4f}", "F-score": "{:.3f}", "stray": "{:d}",
           "uncovered %": "{:.1f}"}
    body = "".join(f"<tr><td>{k}</td>" + "".join(f"<td>{fmt.get(c, '{}').format(v[c])}</td>" for c in cols)
                   + "</tr>" for k, v in rows.items())
    return HTML(f"<table><tr><th></th>{''.join(f'<th>{c}</th>' for c in cols)}</tr>{body}</table>")


shape = load_real(SHAPE)
points = shape["surface_points"]
print(f"{shape['source']} ({shape['split']} split): {len(points)} surface points, network {CATEGORY}.pt")

# %% [markdown]
# ## 1. The network alone on a real table
#
# `abstract_batch` is the inference path of every command (`fine2coarse abstract`, `evaluate`): predict, keep
# γ > 0.5, drop the surplus cuboids, [refine], merge at θ_merge. Without refinement we see what the network
# predicts. The panels share one camera and one scale, over a faint copy of the shape.

# %%
network = abstract_batch(model, cfg, [shape], category=CATEGORY)[0].merged
abstraction_plotter(points, [("network", network)], title=SHAPE).show()
display(table({"network": scores(network, shape)}))

# %% [markdown]
# ## 2. What IoU misses
#
# A table is a top and four thin legs. A leg is a few percent of the volume and of the surface, so an abstraction
# that misses a leg, or carries a cuboid floating beside the table, loses little IoU (a volume ratio) and little CD
# (a mean over all points). Three measures look at the parts instead (`fine2coarse/metrics.py`, all on shapes of
# unit diagonal):
#
# - **F-score at τ** (τ = 0.02 of the diagonal; Tatarchenko et al. 2019): precision P = the share of points sampled
#   on the cuboids' surfaces within τ of the shape's surface, recall R = the share of the shape's surface points
#   within τ of a cuboid's surface, F = 2PR / (P + R). A floating cuboid costs precision, a missed part recall.
# - **Stray cuboids**: a cuboid whose surface points lie, in the median, farther than `metrics.STRAY_DISTANCE` from
#   the shape's surface: it stands where the shape is not.
# - **Uncovered share**: the share of the shape's surface points farther than `metrics.UNCOVERED_DISTANCE` from
#   every solid cuboid (0 inside a cuboid): the surface no part stands for.
#
# To see the difference, take a good abstraction (refined with the structure moves, section 4) and break it on
# purpose: remove its smallest cuboid (a leg), or add a thin stick beside the table.

# %%
good = abstract_batch(model, cfg, [{**shape}], category=CATEGORY, refine_steps=STEPS)[0].merged
smallest = int(np.argmin(np.prod(good.half_size, axis=1)))
no_leg = good.subset([m for m in range(len(good)) if m != smallest])
lo, hi = points.min(0), points.max(0)
stick = ([hi[0] + 0.08, 0.5 * (lo[1] + hi[1]), 0.0], [0.015, 0.2, 0.015])  # beside the table: centre, half size
with_stick = CuboidSet.from_boxes(np.vstack([good.translation, stick[0]]), np.vstack([good.half_size, stick[1]]),
                                  np.vstack([good.rotation, [1.0, 0.0, 0.0, 0.0]]))
rows = {"good": scores(good, shape), "one leg removed": scores(no_leg, shape),
        "a stick added": scores(with_stick, shape)}
display(table(rows))
abstraction_plotter(points, [("good", good), ("one leg removed", no_leg), ("a stick added", with_stick)],
                        cell=(300, 300)).show()

# %% [markdown]
# Read the table by rows: removing a leg or adding a stick moves IoU by about one point, and CD and the F-score a
# little: the three average over the whole shape. The two counts that look at parts say what broke: the missing leg
# is the uncovered share (from nothing to a few percent of the surface), the stick is the one stray cuboid. On the
# real development meshes (`docs/results.md#structure-floating-cuboids-and-missing-parts`,
# `docs/results/structure.json`) the shipped networks alone leave a stray cuboid on 18 % of the chairs and 41 % of
# the tables, which IoU does not show.
#
# **τ decides what counts as covered.** The slider sets τ; the shape's surface points are drawn green where a
# cuboid's surface is within τ (they count for recall) and red where none is. Switch between the abstractions above:
# at a small τ only a tight fit counts, at a large one a missing leg next to a cuboid counts as if it were covered.
# Under `make lab` the view is live: turn it while you slide.

# %%
abstractions = {"network": network, "good": good, "one leg removed": no_leg, "a stick added": with_stick}


def draw_tau(plotter, tau, which):
    cs = abstractions[which]
    near = metrics.cuboid_distances(points, cs) <= tau
    vis.add_points(plotter, points[near], color="#2a9d3a", size=3)
    vis.add_points(plotter, points[~near], color="#d62828", size=4)
    vis.add_cuboids(plotter, cs, opacity=0.35)
    vis.y_up(plotter)
    f = metrics.fscore(cs, points, tau)
    return (f"{which}, τ = {tau:.3f}: precision {f['precision']:.3f}, recall {f['recall']:.3f}, "
            f"F-score {f['fscore']:.3f}")


tau_view = vis.live_scene(draw_tau, tau=vis.float_slider("τ", 0.005, 0.08, metrics.FSCORE_TAU, step=0.005),
                          which=vis.dropdown("cuboids", list(abstractions)), window_size=(520, 420),
                          title="the F-score's τ on the real table")
tau_view

# %%
# The same from code, on a second, hidden copy: the picture follows τ, and a larger τ never lowers recall.
probe = vis.live_scene(draw_tau, tau=vis.float_slider("τ", 0.005, 0.08, 0.01, step=0.005),
                       which=vis.dropdown("cuboids", list(abstractions)), live=False)
small_png, small = probe.pngs[0], probe.text
probe.set(tau=0.08)
assert probe.pngs[0] != small_png
assert metrics.fscore(network, points, 0.08)["recall"] >= metrics.fscore(network, points, 0.01)["recall"]
print(small, "\n" + probe.text)

# %% [markdown]
# ## 3. Why gradient steps cannot re-seat a cuboid
#
# Refinement (`fine2coarse/refine.py`) fits the kept cuboids to this one shape with the reconstruction losses of
# training (Eq. 1 and Eq. 3 of notebook 04, γ held at 1). Look at what pulls on a cuboid:
#
# - Eq. 1 (primitives → points) pulls each sample p_j^m of cuboid m towards its **nearest** surface point, and
#   charges the cuboid its area times their mean distance: a cuboid far from everything shrinks where it stands,
#   and one near a part that another cuboid covers is pulled onto that part, not towards the part nobody covers.
# - Eq. 3 (points → primitives) pulls each surface point's **nearest** cuboid towards it, and only that one.
#
# The network's stray cuboid here is the thin bar under the table, from one leg to another. The points of
# both legs have that bar as their nearest cuboid, so Eq. 3 pulls it towards both at once and it stays stretched
# between them; shrinking it onto one leg would uncover the other, so every small step raises the loss: a local
# minimum. What would help is a second cuboid, one per leg, and no gradient creates a cuboid or carries one across
# the shape from where it covers nothing. Refinement alone, for more and more steps (`structure_moves=False`),
# lowers its loss and leaves the structure as it is:

# %%
sweep = (0, STEPS // 2, STEPS) if FAST else (0, 50, 100, 200, 400)
rows = {}
for steps in sweep:
    ab = abstract_batch(model, cfg, [shape], category=CATEGORY, refine_steps=steps, structure_moves=False)[0]
    loss = ab.refine.get("loss_after", float("nan")) if steps else float("nan")
    rows[f"{steps} steps, no moves" + ("" if steps == 0 else f" (loss {loss:.4f})")] = scores(ab.merged, shape)
no_moves = ab.merged
display(table(rows))

# %% [markdown]
# ## 4. Re-seating: the structure moves
#
# Refinement with moves (`refine.refine_with_moves`, what `--refine` runs) alternates the gradient steps with one
# discrete step, `refine.restructure`:
#
# 1. the **spare** cuboids: the stray ones, and those that cover (within `refine.MOVE_RADIUS`, the F-score's τ)
#    fewer than 1 % of the points on their own and are the nearest cuboid of fewer than 1 %
#    (`refine.spare_cuboids`);
# 2. the **uncovered clusters**: the points farther than that distance from every cuboid, linked into connected
#    groups (`refine.uncovered_clusters`), largest first;
# 3. each cluster gets a spare cuboid, **re-seated** as the cluster's oriented box (`refine.cluster_box`); with no
#    spare one left, a cuboid is **added** (up to `refine.max_cuboids`);
# 4. a cuboid that fits its points loosely is **split** in two (by a plane across one of its axes or a 2-means split
#    of its points, `refine.split_moves`) when that gains F-score at τ; spare cuboids left over are **removed**.
#
# Then gradient steps fit the new set again. A re-seated or added cuboid takes a fresh global index (from κ_max on):
# no latent predicted it. Here is one round on the refined cuboids of section 3: the uncovered points (red, on the
# third panel), the boxes the moves put there (fourth), and the result after the whole refinement (last).

# %%
cap = refine.max_cuboids(cfg, CATEGORY, len(no_moves))
moved, moves = refine.restructure(no_moves, points, cap, first_index=cfg.kappa_max)
spare = [m for m in range(len(no_moves)) if int(no_moves.index[m]) not in set(moved.index.tolist())]
clusters = refine.uncovered_clusters(no_moves.subset([m for m in range(len(no_moves)) if m not in spare]), points,
                                     refine.MOVE_RADIUS)
print(f"spare cuboids (positions) {spare}; uncovered clusters of {[len(c) for c in clusters]} points; moves {moves}")
with_moves = abstract_batch(model, cfg, [shape], category=CATEGORY, refine_steps=STEPS)[0]
pl = abstraction_plotter(points, [("network", network), (f"{STEPS} steps, no moves", no_moves),
                                      ("one round of moves", moved), ("refined with moves", with_moves.merged)],
                             cell=(280, 300))
pl.subplot(0, 2)
for c in clusters:
    vis.add_points(pl, c, color="red", size=5)
pl.show()
print("moves of the whole refinement:", with_moves.refine["moves"])
display(table({"network": scores(network, shape), "refined, no moves": scores(no_moves, shape),
               "refined with moves": scores(with_moves.merged, shape)}))

# %% [markdown]
# ## 5. Every real test shape, with and without the moves
#
# The same comparison on the real test chairs and tables of `data_samples/real` (the moves cost gradient steps
# only on the shapes they change). On the larger development collections (`docs/results/structure.json`) the
# refined abstractions with moves reach an F-score of 0.882 on chairs and 0.901 on tables, against 0.665 and 0.676
# for the network alone, with no stray cuboid left.

# %%
summary = {}
for category in ("chair", "table"):
    net, ncfg, _ = load_model(CHECKPOINTS / f"{category}.pt")
    recs = real.records("test", category)[: 3 if FAST else None]
    shapes = [{**real.load(r), "source": r["source"], "category": category} for r in recs]
    for label, kw in (("network", {}), ("refined, no moves", {"refine_steps": STEPS, "structure_moves": False}),
                      ("refined with moves", {"refine_steps": STEPS})):
        got = [scores(ab.merged, s) for ab, s in zip(abstract_batch(net, ncfg, shapes, category=category, **kw),
                                                         shapes)]
        summary[f"{category}: {label}"] = {
            "Num": int(round(np.mean([g["Num"] for g in got]))), "IoU %": np.mean([g["IoU %"] for g in got]),
            "CD": np.mean([g["CD"] for g in got]), "F-score": np.mean([g["F-score"] for g in got]),
            "stray": sum(g["stray"] > 0 for g in got), "uncovered %": np.mean([g["uncovered %"] for g in got])}
print("means over the test shapes of each category; 'stray' = shapes with a stray cuboid")
display(table(summary))

# %% [markdown]
# ## 6. One network for every category, on a lamp and a mug
#
# `data_samples/checkpoints/any.pt` was trained on the four categories together with random assemblies of parts
# (`docs/training.md`): it has seen no lamp and no mug. We build both from trimesh primitives (a disc, a pole and a
# cone; a thin-walled cylinder with a bottom and a torus handle), write them as OBJ files like a user's, and read
# them through `prepare`'s path (`inputs.list_inputs`: cleaning, normalising, sampling X_S and X_V). For each
# shape: its mesh, the network alone, and refined with the moves.

# %%
import trimesh
from trimesh.transformations import rotation_matrix

from fine2coarse.inputs import list_inputs

folder = WORK / "other_shapes"
folder.mkdir(parents=True, exist_ok=True)
z_to_y = rotation_matrix(-np.pi / 2, [1, 0, 0])  # trimesh builds along +z; the course's frame is +y up
base = trimesh.creation.cylinder(radius=0.25, height=0.05, sections=32)
pole = trimesh.creation.cylinder(radius=0.025, height=0.9, sections=16).apply_translation([0, 0, 0.45])
shade = trimesh.creation.cone(radius=0.3, height=0.35, sections=32).apply_translation([0, 0, 0.75])
trimesh.util.concatenate([base, pole, shade]).apply_transform(z_to_y).export(folder / "lamp.obj")
wall = trimesh.creation.annulus(r_min=0.3, r_max=0.34, height=0.8, sections=48)
bottom = trimesh.creation.cylinder(radius=0.34, height=0.04, sections=48).apply_translation([0, 0, -0.38])
handle = trimesh.creation.torus(major_radius=0.2, minor_radius=0.04)
handle.apply_transform(rotation_matrix(np.pi / 2, [1, 0, 0])).apply_translation([0.38, 0, 0])
trimesh.util.concatenate([wall, bottom, handle]).apply_transform(z_to_y).export(folder / "mug.obj")

any_model, any_cfg, _ = load_model(CHECKPOINTS / "any.pt")
others = [load() for _, load in list_inputs(folder, volume_points=True)]
alone = abstract_batch(any_model, any_cfg, others)
refined = abstract_batch(any_model, any_cfg, others, refine_steps=STEPS)
for s, a, r in zip(others, alone, refined):
    name = os.path.basename(s["source"])
    m = trimesh.load(folder / name, force="mesh")  # the mesh in the cuboids' frame: normalised like prepare
    v = (np.asarray(m.vertices) - s["center"]) / s["scale"]
    abstraction_plotter((v, np.asarray(m.faces)), [("any.pt alone", a.merged), ("refined with moves", r.merged)],
                            title=name, cell=(300, 300)).show()
    sa, sr = metrics.structure_metrics(a.merged, s["surface_points"]), metrics.structure_metrics(r.merged,
                                                                                                 s["surface_points"])
    print(f"{name}: F-score {sa['fscore']:.3f} -> {sr['fscore']:.3f}, stray {sa['stray']} -> {sr['stray']}, "
          f"uncovered {100 * sa['uncovered']:.1f} % -> {100 * sr['uncovered']:.1f} %, moves {r.refine['moves']}")

# %% [markdown]
# The network alone finds the lamp's base, pole and shade as boxes but leaves the shade's rim and cone uncovered; the
# moves put boxes on what it missed and split the shade's box, so the cone becomes a few stacked boxes. On the mug it
# covers the body and misses the handle, and the moves give the handle a box of its own. The mug also shows the
# limit of the representation: cuboids are solid, so the hollow inside is filled (the surface measures do not
# object: the inside has no surface points).
#
# ## Implement it
#
# **★ The uncovered share.** `my_uncovered_share(cuboids, points, threshold)`: the share of the points (N, 3)
# farther than `threshold` from every **solid** cuboid of the CuboidSet (distance 0 inside). Use
# `geometry.point_cuboid_distance(points[None], *cuboids.tensors(torch.float64), solid=True)` ((1, N, M)
# distances).

# %%
def my_uncovered_share(cuboids, points, threshold):
    raise NotImplementedError  # your code: a float in [0, 1]


# %%
from fine2coarse.course import check_exercise, random_cuboid_set

rng = np.random.default_rng(11)
clouds = [rng.uniform(-0.3, 0.3, (400, 3)) for _ in range(3)] + [points]
cases = [(random_cuboid_set(rng, m), x, t) for m, x, t in zip((1, 4, 8, 6), clouds, (0.0, 0.03, 0.05, 0.03))]
cases.append((good, points, 0.03))
check_exercise(my_uncovered_share, metrics.uncovered_share, cases, name="my_uncovered_share")

# %% [markdown]
# **★★ The F-score at τ.** `my_fscore(cuboids, points, tau, n, seed)` -> {"precision", "recall", "fscore"}:
# precision over `metrics.sample_cuboid_surfaces(cuboids, n, seed)` (distance to the nearest of `points`; a
# `scipy.spatial.cKDTree` finds it), recall over `points` (exact distance to the cuboids' surfaces:
# `metrics.cuboid_distances(points, cuboids)`), a point counts when its distance is ≤ τ, F = 2PR / (P + R), and 0
# when P + R = 0.

# %%
def my_fscore(cuboids, points, tau, n, seed):
    raise NotImplementedError  # your code: {"precision": ..., "recall": ..., "fscore": ...}


# %%
f_cases = [(c, x, tau, 512, k) for k, ((c, x, _), tau) in enumerate(zip(cases, (0.02, 0.05, 0.02, 0.01, 0.02)))]
check_exercise(my_fscore, lambda c, x, tau, n, seed: metrics.fscore(c, x, tau, n, seed), f_cases, name="my_fscore")

# %% [markdown]
# **★★★ The uncovered clusters.** `my_cluster_sizes(cuboids, points, radius, link, min_share)`: the sizes of the
# clusters the moves re-seat cuboids on, largest first: take the points farther than `radius` from every solid
# cuboid; when there are fewer than max(2, min_share · N) of them, return []; link two of them when they are at most
# `link` apart (`cKDTree.query_pairs`), split them into connected components
# (`scipy.sparse.csgraph.connected_components`) and return the sizes of those with at least min_share · N points,
# largest first. The checker compares with `[len(c) for c in refine.uncovered_clusters(...)]` on the real table
# with one or two of its cuboids taken away.

# %%
def my_cluster_sizes(cuboids, points, radius, link, min_share):
    raise NotImplementedError  # your code: a list of ints, largest first


# %%
c_cases = [(good.subset([m for m in range(len(good)) if m not in drop]), points, 0.03, link, 0.01)
           for drop, link in (((0,), 0.04), ((smallest,), 0.04), ((0, smallest), 0.02), ((), 0.04))]
c_cases.append((random_cuboid_set(rng, 3), clouds[0], 0.02, 0.08, 0.01))
check_exercise(my_cluster_sizes, lambda c, x, r, link, share: [len(k) for k in refine.uncovered_clusters(
    c, x, r, link, share)], c_cases, name="my_cluster_sizes")

# %% [markdown]
# ## Departures from the paper
#
# Everything in this lesson is beyond the paper, which evaluates with CD, IoU and Num and has no test-time step:
#
# - **Three structure measures** (`fine2coarse/metrics.py`): the F-score at τ = 0.02 of the diagonal, stray
#   cuboids (median surface distance above `STRAY_DISTANCE`) and the uncovered share (solid distance above
#   `UNCOVERED_DISTANCE`), "in units of the diagonal"; their thresholds are the project's.
# - **Refinement** (`fine2coarse/refine.py`): "gamma is held fixed at 1 for every kept cuboid", "Delta_i^m of
#   Eq. 4 is the exact point-cuboid distance", Adam with a cosine-annealed learning rate.
# - **Structure moves**: "gradient steps first, then the moves, then half as many steps for the shapes the moves
#   changed, at most MOVE_ROUNDS times"; re-seating, adding, splitting and removing cuboids; "for a single mesh the count follows the shape: one cuboid per uncovered
#   part, up to" 2 κ_min of the category; a re-seated or added cuboid takes a fresh index, so co-segmentation
#   (09) votes for it apart from every network cuboid.
# - **`any.pt`**: one network trained on every category and on random part assemblies; the paper trains one
#   network per category.

# %% [markdown]
# ## Summary
#
# - IoU and CD average over the whole shape; a missed leg or a floating cuboid is a few percent of either. The
#   F-score at τ, the stray cuboids and the uncovered share look at parts and see them.
# - Gradient steps on Eq. 1 and Eq. 3 pull only the nearest cuboid of each point and the nearest points of each
#   cuboid: they fit the cuboids where they are and cannot carry one across the shape.
# - The structure moves are the discrete step that can: spare cuboids are re-seated on the uncovered clusters (or
#   cuboids added, up to a cap), loose cuboids split, then the gradient steps fit them again.
# - `any.pt` with `--refine` gives usable abstractions of shapes outside its categories; solid cuboids still fill
#   what is hollow.
#
# ## Exercises
#
# 1. **★ τ decides.** Compute the F-score of the network's and of the refined abstraction of section 4 for τ from
#    0.005 to 0.08 of the diagonal. Where do they differ most, and what does a large τ forgive?
# 2. **★★ Where the network leaves gaps.** For every real test chair and table, count the uncovered clusters of the
#    network's abstraction (`refine.uncovered_clusters`) and of the refined one without moves. Which parts are they
#    (look at the pictures)?
# 3. **★★ Your own shape.** Build another shape from trimesh primitives (a stool, a bottle, a shelf) and abstract
#    it with `any.pt` with and without the moves. Which part does the network miss?
#
# Solutions: `notebooks/solutions/11_structure_solutions.py`.
