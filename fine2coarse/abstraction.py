"""The paper's inference path, once: from a trained network and a shape's surface points to its abstraction.

    fit the point count -> predict -> keep at least one -> discard surplus -> [refine] -> merge

    >>> ab = abstract_points(model, cfg, points, category="chair")              # doctest: +SKIP
    >>> ab.merged, ab.kept, ab.active, ab.empty                                  # doctest: +SKIP
    >>> abs_ = abstract_batch(model, cfg, shapes, seed=0, refine_steps=100)      # doctest: +SKIP

1. fit the point count: the network sees a seeded subset of cfg.num_points surface points
   (inference.fit_point_count; the subset seed is metrics.shape_seed(seed, source) unless given).
2. predict: every active latent's cuboid with its gamma (inference.predict_cuboid_sets), `active`.
3. keep at least one: the cuboids with gamma > 0.5 (the paper); when none, the most likely one stands in
   and the abstraction is marked `empty` (keep_at_least_one).
4. discard surplus (a departure from the paper, keep_surplus=False): a kept cuboid that is the nearest
   cuboid of fewer than SURPLUS_SHARE of the surface points the network saw covers no part. L_abs keeps
   kappa_min cuboids alive whatever the shape, and Eq. 1 weights a cuboid by its area, so a cuboid the shape
   has no part for shrinks to a speck (docs/results.md#surplus-cuboids). Such a cuboid
   still counts in the paper's Num. It is dropped from `kept`; the others keep their position order, global
   index and ancestor mask (nothing is renumbered). The nearest-cuboid rule is the one of
   diagnostics.summarize_prediction (distance to the cuboid's surface, also from inside). At least the
   cuboid with the largest share stays.
5. refine (beyond the paper, refine_steps > 0): refine.py fits the kept cuboids to the shape's own surface
   and volume points (index, ancestors and gamma are kept), then re-seats spare cuboids on uncovered parts, adds
   cuboids for uncovered parts up to refine.max_cuboids and removes the spare ones (refine.refine_with_moves;
   a re-seated or added cuboid takes a fresh index from cfg.kappa_max on).
6. merge: greedy merging at theta_merge (merge.py) of `kept`; theta_merge <= 0: no merging.

`Abstraction.existing` holds the cuboids after step 3 (the paper's C, with the surplus), `kept` after step 5.

DECISION: the surplus cuboids go before refinement: specks that refinement grows onto a part in some shapes and
not in others cost co-segmentation consistency (evidence: docs/results.md#surplus-cuboids).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from fine2coarse.cuboids import CuboidSet
from fine2coarse.diagnostics import EMPTY_SHARE

# DECISION: a kept cuboid is surplus below the 1 % of the surface points that diagnostics.summarize_prediction calls
# "empty": fewer cuboids at the same CD and IoU (evidence: docs/results.md#surplus-cuboids).
SURPLUS_SHARE = EMPTY_SHARE


@dataclass
class Abstraction:
    """One shape's abstraction and the steps that made it (normalised frame)."""

    active: CuboidSet  # every active latent with its gamma as predicted (the existing ones refined, if refined)
    existing: CuboidSet  # gamma > 0.5 (at least one), as predicted: the paper's C
    kept: CuboidSet  # existing without the surplus cuboids (all of them with keep_surplus), refined when asked
    merged: CuboidSet  # Ĉ: kept, merged at merge_threshold (kept itself when merge_threshold <= 0)
    merge_threshold: float
    empty: bool = False  # no cuboid had gamma > 0.5; the most likely one stands in
    surplus: CuboidSet | None = None  # the discarded cuboids (None with keep_surplus)
    predicted: CuboidSet | None = None  # kept before refinement (None without refinement)
    refine: dict = field(default_factory=dict)  # {"steps", "loss_before", "loss_after"} when refined


# -------------------------------------------------------------------------------------------------
def keep_at_least_one(cuboids: CuboidSet) -> tuple[CuboidSet, bool]:
    """(cuboids, False), or when no cuboid has γ > 0.5: (the same with the most likely one's γ set to 1, True).

    DECISION: a prediction with no existing cuboid has no surface for the Chamfer distance. Skipping such
    shapes would hide the failure, so the most likely cuboid stands in and the row is marked "empty";
    the table's printout counts them. A trained network keeps κ_min cuboids above 0.5 (L_abs), so this
    only happens to barely trained ones.
    """
    if len(cuboids) == 0 or (cuboids.existence > 0.5).any():
        return cuboids, False
    g = cuboids.existence.copy()
    g[int(np.argmax(g))] = 1.0
    return dataclasses.replace(cuboids, existence=g, ancestors=list(cuboids.ancestors)), True


def coverage_shares(cuboids: CuboidSet, points) -> np.ndarray:
    """Share of the points whose nearest cuboid (distance to its surface) is each cuboid. points (N, 3) -> (M,)."""
    if len(cuboids) == 0:
        return np.zeros(0)
    nearest = cuboids.nearest_cuboid(points)
    return np.bincount(nearest, minlength=len(cuboids)) / max(1, len(nearest))


def discard_surplus(cuboids: CuboidSet, points, share: float = SURPLUS_SHARE) -> tuple[CuboidSet, CuboidSet]:
    """(kept, surplus): the cuboids nearest to at least `share` of the points, and the others (step 4 of the
    module docstring). Both keep the input order, indices and ancestors; the best-covering cuboid is always kept."""
    shares = coverage_shares(cuboids, points)
    keep = shares >= share
    if len(cuboids) and not keep.any():
        keep[int(np.argmax(shares))] = True
    return cuboids.subset(keep), cuboids.subset(~keep)


# -------------------------------------------------------------------------------------------------
def abstract_batch(
    model,
    cfg,
    shapes: list[dict],
    *,
    category: str | None = None,
    seed: int = 0,
    merge_threshold: float | None = None,
    refine_steps: int = 0,
    refine_lr: float | None = None,
    keep_surplus: bool = False,
    subset_seeds: list[int] | None = None,
    batch_size: int = 16,
    progress: bool = False,
    structure_moves: bool = True,
) -> list[Abstraction]:
    """The abstraction of every shape (see the module docstring). -> one Abstraction per shape, in order.

    shapes: dicts with `surface_points` (P, 3) in the normalised frame and optionally `volume_points`
    (Q, 3) (needed for refinement's L_vol), `source`, `center`, `scale`, `up_rotation` (the frame, carried
    into every CuboidSet), `category`.
    category: picks theta_merge (default: each shape's `category`); merge_threshold overrides it (<= 0: none).
    subset_seeds: the seed of each shape's point subset (default metrics.shape_seed(seed, source)).
    structure_moves: with refinement, re-seat, add and remove cuboids where the surface is uncovered or a cuboid
    is spare (refine.refine_with_moves); False: gradient steps alone.
    """
    from fine2coarse.inference import fit_point_count, predict_cuboid_sets
    from fine2coarse.merge import merge_cuboids
    from fine2coarse.metrics import shape_seed

    if refine_steps < 0:
        raise ValueError(f"refine steps = {refine_steps}: expected 0 or more")
    from fine2coarse.geometry import check_points

    sources = [str(s.get("source", "")) for s in shapes]
    for i, (s, src) in enumerate(zip(shapes, sources)):  # one line naming the shape, not an error deep in the network
        check_points(np.asarray(s["surface_points"]), f"{src or f'shape {i}'}: surface_points", batched=False)
        if s.get("volume_points") is not None and len(s["volume_points"]):
            check_points(np.asarray(s["volume_points"]), f"{src or f'shape {i}'}: volume_points", batched=False)
    if subset_seeds is None:
        subset_seeds = [shape_seed(seed, src) for src in sources]
    clouds = [fit_point_count(s["surface_points"], cfg.num_points, k) for s, k in zip(shapes, subset_seeds)]
    predicted = predict_cuboid_sets(
        model, clouds, sources=sources, centers=[s.get("center", np.zeros(3)) for s in shapes],
        scales=[float(s.get("scale", 1.0)) for s in shapes], batch_size=batch_size,
    )
    # the frame travels with the cuboids (cuboids.py): R_up of a shape prepared with another up axis
    predicted = [cs if s.get("up_rotation") is None else dataclasses.replace(cs, up_rotation=s["up_rotation"])
                 for cs, s in zip(predicted, shapes)]
    kept_empty = [keep_at_least_one(cs) for cs in predicted]
    existing = [cs.existing() for cs, _ in kept_empty]
    kept, surplus = list(existing), [None] * len(shapes)
    if not keep_surplus:
        split = [discard_surplus(e, c) for e, c in zip(existing, clouds)]
        kept, surplus = [k for k, _ in split], [x for _, x in split]
    infos: list[dict] = [{} for _ in shapes]
    before = [None] * len(shapes)
    if refine_steps > 0:
        from fine2coarse import refine

        before = list(kept)
        caps = [refine.max_cuboids(cfg, category or s.get("category") or None, len(k)) for s, k in zip(shapes, kept)]
        kept, infos = refine.refine_with_moves(
            kept, [s["surface_points"] for s in shapes], [s.get("volume_points") for s in shapes], cfg,
            steps=refine_steps, lr=refine.LR if refine_lr is None else refine_lr, seeds=subset_seeds, caps=caps,
            first_index=cfg.kappa_max, batch_size=batch_size, progress=progress, moves=structure_moves,
        )
        infos = [{"steps": refine_steps, **i} for i in infos]
        predicted = [_with_refined(p, k) for p, k in zip(predicted, kept)]
    out = []
    for b, shape in enumerate(shapes):
        cat = category or shape.get("category") or None
        theta = cfg.merge_threshold_for(cat) if merge_threshold is None else float(merge_threshold)
        merged = merge_cuboids(kept[b], theta, cfg.eps_size) if theta > 0 else kept[b].existing()
        out.append(Abstraction(predicted[b], existing[b], kept[b], merged, theta, kept_empty[b][1], surplus[b],
                               before[b], infos[b]))
    return out


def abstract_points(model, cfg, points, *, category: str | None = None, seed: int = 0,
                    merge_threshold: float | None = None, refine_steps: int = 0, volume_points=None,
                    keep_surplus: bool = False, source: str = "", center=None, scale: float = 1.0,
                    up_rotation=None, subset_seed: int | None = None) -> Abstraction:
    """The abstraction of one shape's surface points (P, 3) (normalised frame); see abstract_batch."""
    shape = {"surface_points": points, "source": source, "scale": scale,
             "center": np.zeros(3) if center is None else center, "up_rotation": up_rotation}
    if volume_points is not None:
        shape["volume_points"] = volume_points
    return abstract_batch(model, cfg, [shape], category=category, seed=seed, merge_threshold=merge_threshold,
                          refine_steps=refine_steps, keep_surplus=keep_surplus,
                          subset_seeds=None if subset_seed is None else [subset_seed])[0]


def abstract_dataset(model, cfg, data, *, split: str | None = None, category: str | None = None,
                     progress: bool = True, batch_size: int = 16, **options):
    """The abstraction of every ok shape of a prepared dataset (a folder or a PreparedDataset).

    -> (items, skipped): items are (record, arrays, Abstraction) in manifest order, skipped
    {"source", "reason"} for shapes that could not be read. options go to abstract_batch.
    """
    from tqdm.auto import tqdm

    from fine2coarse.data.dataset import PreparedDataset

    ds = data if isinstance(data, PreparedDataset) else PreparedDataset(data)
    records = ds.records(split=split, category=category)
    if not records:
        raise ValueError(f"{ds.root}: no usable shapes with split={split} and category={category}")
    items, skipped = [], []
    bar = tqdm(total=len(records), desc=f"predict {category or 'all'}", disable=not progress)
    for start in range(0, len(records), batch_size):
        batch = []
        for rec in records[start:start + batch_size]:
            try:
                arrays = ds.load(rec)
                if "surface_points" not in arrays:
                    raise ValueError(f"{ds.path(rec)}: no 'surface_points' array")
                batch.append((rec, arrays))
            except (ValueError, OSError, KeyError) as e:
                skipped.append({"source": rec.get("source", rec["file"]), "reason": str(e)})
        if batch:
            shapes = [{**a, "source": str(a.get("source", r["source"]))} for r, a in batch]
            abstractions = abstract_batch(model, cfg, shapes, category=category, batch_size=batch_size, **options)
            items += [(r, a, ab) for (r, a), ab in zip(batch, abstractions)]
        bar.update(len(records[start:start + batch_size]))
    bar.close()
    return items, skipped


def _with_refined(unmerged: CuboidSet, refined: CuboidSet) -> CuboidSet:
    """unmerged with the parameters of the refined cuboids put in their slots (matched by global index)."""
    slot = {int(i): k for k, i in enumerate(refined.index)}
    r, t, s = unmerged.rotation.copy(), unmerged.translation.copy(), unmerged.half_size.copy()
    for m, i in enumerate(unmerged.index):
        k = slot.get(int(i))
        if k is not None:
            r[m], t[m], s[m] = refined.rotation[k], refined.translation[k], refined.half_size[k]
    return dataclasses.replace(unmerged, rotation=r, translation=t, half_size=s, existence=unmerged.existence.copy(),
                               index=unmerged.index.copy(), ancestors=list(unmerged.ancestors))
