"""Cuboid predictions for the shapes of a prepared dataset, as the downstream commands use them.

    >>> shapes, cfg, meta = predict_dataset("data_samples/checkpoints/chair.pt", "data_samples/chair")  # doctest: +SKIP
    >>> shapes[0].unmerged, shapes[0].merged, shapes[0].arrays["surface_labels"]                      # doctest: +SKIP

Each shape is predicted exactly as `fine2coarse abstract` does it: the network sees a seeded subset of
`cfg.num_points` stored surface points (seed from the run seed and the shape's source), and the merged
abstraction is `merge_cuboids` at the category's theta_merge. A prediction with no cuboid above
gamma = 0.5 keeps its most likely one (`evaluate.keep_at_least_one`) and is counted in `empty`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fine2coarse.cuboids import CuboidSet


@dataclass
class PredictedShape:
    """One shape of a dataset with its arrays and cuboids (normalised frame)."""

    name: str  # the npz path relative to the dataset, without suffix
    record: dict
    arrays: dict
    unmerged: CuboidSet  # every active latent, with its gamma
    merged: CuboidSet  # the abstraction: gamma > 0.5, merged at theta_merge
    empty: bool = False  # no cuboid had gamma > 0.5

    @property
    def source(self) -> str:
        return str(self.arrays.get("source", self.record.get("source", self.name)))

    @property
    def category(self) -> str:
        return str(self.arrays.get("category", self.record.get("category", "")))

    @property
    def subtype(self) -> str:
        return str(self.arrays.get("subtype", self.record.get("subtype", "")) or "")


@dataclass
class Predictions:
    shapes: list = field(default_factory=list)
    skipped: list = field(default_factory=list)  # {"source", "reason"}
    empty: int = 0


def load_checkpoint(checkpoint, device: str = "cpu"):
    """(model, cfg, meta) from a path, or the triple itself passed through."""
    if isinstance(checkpoint, (str, Path)):
        from fine2coarse.inference import load_model

        return load_model(checkpoint, device)
    return checkpoint


def predict_dataset(
    checkpoint,
    data,
    split: str | None = None,
    category: str | None = None,
    merge_threshold: float | None = None,
    seed: int = 0,
    device: str = "cpu",
    progress: bool = True,
    batch_size: int = 16,
):
    """Predict and merge every ok shape of `data` (a folder or a PreparedDataset) of `split` / `category`.

    category defaults to the checkpoint's (meta["category"]); merge_threshold to cfg.merge_threshold_for
    the category (0 or less: no merging, only gamma > 0.5). -> (Predictions, cfg, meta).
    """
    from tqdm.auto import tqdm

    from fine2coarse.data.dataset import PreparedDataset
    from fine2coarse.evaluate import keep_at_least_one
    from fine2coarse.inference import fit_point_count, predict_cuboid_sets
    from fine2coarse.merge import merge_cuboids
    from fine2coarse.metrics import shape_seed

    model, cfg, meta = load_checkpoint(checkpoint, device)
    ds = data if isinstance(data, PreparedDataset) else PreparedDataset(data)
    category = category or meta.get("category")
    records = ds.records(split=split, category=category)
    if not records:
        raise ValueError(f"{ds.root}: no usable shapes with split={split} and category={category}")
    theta = cfg.merge_threshold_for(category) if merge_threshold is None else float(merge_threshold)
    out = Predictions()
    bar = tqdm(total=len(records), desc=f"predict {category or 'all'}", disable=not progress)
    for start in range(0, len(records), batch_size):
        batch = []
        for rec in records[start : start + batch_size]:
            try:
                arrays = ds.load(rec)
                if "surface_points" not in arrays:
                    raise ValueError(f"{ds.path(rec)}: no 'surface_points' array")
                batch.append((rec, arrays))
            except (ValueError, OSError, KeyError) as e:
                out.skipped.append({"source": rec.get("source", rec["file"]), "reason": str(e)})
        if batch:
            pts = [
                fit_point_count(a["surface_points"], cfg.num_points,
                                shape_seed(seed, str(a.get("source", r["source"]))))
                for r, a in batch
            ]
            sets = predict_cuboid_sets(
                model, pts, sources=[str(a.get("source", r["source"])) for r, a in batch],
                centers=[a.get("center", np.zeros(3)) for _, a in batch],
                scales=[float(a.get("scale", 1.0)) for _, a in batch],
            )
            for (rec, arrays), cs in zip(batch, sets):
                kept, empty = keep_at_least_one(cs)
                merged = merge_cuboids(kept, theta, cfg.eps_size) if theta > 0 else kept.existing()
                name = str(Path(rec["file"]).with_suffix(""))
                out.shapes.append(PredictedShape(name, rec, arrays, cs, merged, empty))
                out.empty += int(empty)
        bar.update(len(records[start : start + batch_size]))
    bar.close()
    return out, cfg, meta
