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
# # 11 · Structure: solutions
#
# Solutions to the implement-it exercises and the exercises of `11_structure`. The first code cell loads what the
# others use (the real table of the lesson, its network, refined and not).
#
# **Runtime** (measured on 2 CPU cores shared with other work, one torch thread: `docs/results/course_times.json`):
# learner mode 24 to 47 s, fast mode (`F2C_FAST=1`) 12 to 20 s.

# %% tags=["parameters"]
import os

FAST = os.environ.get("F2C_FAST", "0") == "1"
STEPS = 100 if FAST else 200

# %%
import numpy as np
import torch
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from fine2coarse import course, geometry, metrics, refine
from fine2coarse.abstraction import abstract_batch
from fine2coarse.checkpoints import load_model
from fine2coarse.course import check_exercise, random_cuboid_set
from fine2coarse.data.dataset import PreparedDataset

real = PreparedDataset(course.samples_dir() / "real")
model, cfg, _ = load_model(course.checkpoint("table"))
rec = next(r for r in real.records("test", "table") if r["source"].endswith("/kaykit_table_medium.obj"))
shape = {**real.load(rec), "source": rec["source"], "category": "table"}
points = shape["surface_points"]
network = abstract_batch(model, cfg, [shape], category="table")[0].merged
good = abstract_batch(model, cfg, [shape], category="table", refine_steps=STEPS)[0].merged
smallest = int(np.argmin(np.prod(good.half_size, axis=1)))

# %% [markdown]
# ## Implement it: ★ the uncovered share
#
# The minimum over the cuboids of the solid distance, compared with the threshold. The checker's cases are the
# lesson's.

# %%
def my_uncovered_share(cuboids, points, threshold):
    d = geometry.point_cuboid_distance(torch.as_tensor(points, dtype=torch.float64)[None],
                                       *cuboids.tensors(torch.float64), solid=True)  # (1, N, M)
    return float((d[0].min(-1).values > threshold).double().mean())


rng = np.random.default_rng(11)
clouds = [rng.uniform(-0.3, 0.3, (400, 3)) for _ in range(3)] + [points]
cases = [(random_cuboid_set(rng, m), x, t) for m, x, t in zip((1, 4, 8, 6), clouds, (0.0, 0.03, 0.05, 0.03))]
cases.append((good, points, 0.03))
assert check_exercise(my_uncovered_share, metrics.uncovered_share, cases, name="my_uncovered_share")
# the surface distance instead of the solid one counts the points inside a cuboid as uncovered: the checker says so
surface_only = lambda c, x, t: float(np.mean(metrics.cuboid_distances(x, c) > t))  # noqa: E731
assert not check_exercise(surface_only, metrics.uncovered_share, cases, name="surface distance")

# %% [markdown]
# ## Implement it: ★★ the F-score at τ

# %%
def my_fscore(cuboids, points, tau, n, seed):
    pred = metrics.sample_cuboid_surfaces(cuboids, n, seed)  # (n, 3) on the cuboids' surfaces
    precision = float(np.mean(cKDTree(points).query(pred, k=1)[0] <= tau))
    recall = float(np.mean(metrics.cuboid_distances(points, cuboids) <= tau))
    f = 0.0 if precision + recall == 0 else 2 * precision * recall / (precision + recall)
    return {"precision": precision, "recall": recall, "fscore": f}


f_cases = [(c, x, tau, 512, k) for k, ((c, x, _), tau) in enumerate(zip(cases, (0.02, 0.05, 0.02, 0.01, 0.02)))]
assert check_exercise(my_fscore, lambda c, x, tau, n, seed: metrics.fscore(c, x, tau, n, seed), f_cases,
                      name="my_fscore")

# %% [markdown]
# ## Implement it: ★★★ the uncovered clusters

# %%
def my_cluster_sizes(cuboids, points, radius, link, min_share):
    lone = points[metrics.cuboid_distances(points, cuboids, solid=True) > radius]
    if len(lone) < max(2, min_share * len(points)):
        return []
    pairs = cKDTree(lone).query_pairs(link, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(lone),) * 2)
    _, label = connected_components(graph, directed=False)
    sizes = np.bincount(label)
    return sorted((int(n) for n in sizes if n >= min_share * len(points)), reverse=True)


c_cases = [(good.subset([m for m in range(len(good)) if m not in drop]), points, 0.03, link, 0.01)
           for drop, link in (((0,), 0.04), ((smallest,), 0.04), ((0, smallest), 0.02), ((), 0.04))]
c_cases.append((random_cuboid_set(rng, 3), clouds[0], 0.02, 0.08, 0.01))
assert check_exercise(my_cluster_sizes, lambda c, x, r, link, share: [len(k) for k in refine.uncovered_clusters(
    c, x, r, link, share)], c_cases, name="my_cluster_sizes")

# %% [markdown]
# ## Exercise 1 (★): τ decides
#
# A small τ asks for a tight fit everywhere: the refined cuboids fit the parts closely and the network's do not,
# so the two differ most at small τ (here around a hundredth of the diagonal). A τ as large as a leg's distance to the nearest cuboid forgives a missing leg (its
# points are "within τ" of the top or of another leg) and a floating stick near the shape: the F-score tends to 1
# for both, and the structure it was meant to show is gone.

# %%
for tau in (0.005, 0.01, 0.02, 0.04, 0.08):
    a, b = metrics.fscore(network, points, tau), metrics.fscore(good, points, tau)
    print(f"τ = {tau:<5}: network F {a['fscore']:.3f} (P {a['precision']:.3f}, R {a['recall']:.3f})   "
          f"refined F {b['fscore']:.3f} (P {b['precision']:.3f}, R {b['recall']:.3f})")

# %% [markdown]
# ## Exercise 2 (★★): where the network leaves gaps
#
# The clusters are the legs and the rims the network's cuboids stop short of. Refinement without moves closes the
# gaps next to a cuboid (it grows onto the points it is nearest to) and leaves the others: the lesson's table keeps
# two (the legs under its stray bar), and a chair can keep four clusters of about one size, as four legs would be.

# %%
for category in ("chair", "table"):
    net, ncfg, _ = load_model(course.checkpoint(category))
    recs = real.records("test", category)[: 2 if FAST else None]
    shapes = [{**real.load(r), "source": r["source"], "category": category} for r in recs]
    alone = abstract_batch(net, ncfg, shapes, category=category)
    fitted = abstract_batch(net, ncfg, shapes, category=category, refine_steps=STEPS, structure_moves=False)
    for s, a, b in zip(shapes, alone, fitted):
        na = [len(c) for c in refine.uncovered_clusters(a.merged, s["surface_points"], metrics.UNCOVERED_DISTANCE)]
        nb = [len(c) for c in refine.uncovered_clusters(b.merged, s["surface_points"], metrics.UNCOVERED_DISTANCE)]
        print(f"{s['source']:34s} clusters: network {na}, refined without moves {nb}")

# %% [markdown]
# ## Exercise 3 (★★): your own shape
#
# A stool: a round seat on three splayed legs. Here the network leaves part of the surface uncovered, but every
# uncovered leg is next to a cuboid that is nearest to it, so refinement alone covers it and the moves only remove a
# spare cuboid: the moves matter where a part has no nearest cuboid of its own (the lesson's table).

# %%
import trimesh
from trimesh.transformations import rotation_matrix

from fine2coarse.inputs import list_inputs

folder = course.outputs_dir("11_structure_solutions") / "stool"
folder.mkdir(parents=True, exist_ok=True)
parts = [trimesh.creation.cylinder(radius=0.3, height=0.06, sections=32).apply_translation([0, 0, 0.7])]
for k in range(3):
    a = 2 * np.pi * k / 3
    leg = trimesh.creation.cylinder(radius=0.025, height=0.72, sections=12)
    leg.apply_transform(rotation_matrix(0.2, [-np.sin(a), np.cos(a), 0]))  # splayed outwards
    parts.append(leg.apply_translation([0.22 * np.cos(a), 0.22 * np.sin(a), 0.34]))
trimesh.util.concatenate(parts).apply_transform(rotation_matrix(-np.pi / 2, [1, 0, 0])).export(folder / "stool.obj")
any_model, any_cfg, _ = load_model(course.checkpoints_dir() / "any.pt")
stool = [load() for _, load in list_inputs(folder, volume_points=True)]
for label, kw in (("any.pt alone", {}), ("refined, no moves", {"refine_steps": STEPS, "structure_moves": False}),
                  ("refined with moves", {"refine_steps": STEPS})):
    ab = abstract_batch(any_model, any_cfg, stool, **kw)[0]
    s = metrics.structure_metrics(ab.merged, stool[0]["surface_points"])
    print(f"{label:20s} {len(ab.merged)} cuboids, F-score {s['fscore']:.3f}, stray {s['stray']}, "
          f"uncovered {100 * s['uncovered']:.1f} %  {ab.refine.get('moves', '')}")
