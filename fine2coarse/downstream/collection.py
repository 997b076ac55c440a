"""Cuboid predictions for the shapes of a prepared dataset, as the downstream commands use them.

    >>> shapes, cfg, meta = predict_dataset("data_samples/checkpoints/chair.pt", "data_samples/chair")  # doctest: +SKIP
    >>> shapes[0].active, shapes[0].merged, shapes[0].arrays["surface_labels"]                      # doctest: +SKIP

Each shape is abstracted exactly as `fine2coarse abstract` does it, by the one pipeline of
fine2coarse/abstraction.py: the network sees a seeded subset of `cfg.num_points` stored surface points
(seed from the run seed and the shape's source), surplus cuboids are discarded, and the merged
abstraction is `merge_cuboids` at the category's theta_merge. A prediction with no cuboid above
gamma = 0.5 keeps its most likely one (`abstraction.keep_at_least_one`) and is counted in `empty`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from fine2coarse.cuboids import CuboidSet


@dataclass
class PredictedShape:
    """One shape of a dataset with its arrays and cuboids (normalised frame)."""

    name: str  # the npz path relative to the dataset, without suffix
    record: dict
    arrays: dict
    active: CuboidSet  # every active latent, with its gamma (not the table's f2c_unmerged: those are the kept ones)
    merged: CuboidSet  # the abstraction: gamma > 0.5, merged at theta_merge
    empty: bool = False  # no cuboid had gamma > 0.5
    abstraction: object = None  # the abstraction.Abstraction the cuboids come from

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
        from fine2coarse.checkpoints import load_model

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
    refine_steps: int = 0,
    keep_surplus: bool = False,
    structure_moves: bool = True,
):
    """Predict and merge every ok shape of `data` (a folder or a PreparedDataset) of `split` / `category`.

    category defaults to the checkpoint's (meta["category"]); merge_threshold to cfg.merge_threshold_for
    the category (0 or less: no merging, only gamma > 0.5); refine_steps, keep_surplus and structure_moves as in
    abstraction.abstract_batch. -> (Predictions, cfg, meta).
    """
    from fine2coarse.abstraction import abstract_dataset
    from fine2coarse.data.dataset import PreparedDataset

    model, cfg, meta = load_checkpoint(checkpoint, device)
    ds = data if isinstance(data, PreparedDataset) else PreparedDataset(data)
    category = category or meta.get("category")
    items, skipped = abstract_dataset(model, cfg, ds, split=split, category=category, progress=progress,
                                      batch_size=batch_size, seed=seed, merge_threshold=merge_threshold,
                                      refine_steps=refine_steps, keep_surplus=keep_surplus,
                                      structure_moves=structure_moves)
    out = Predictions(skipped=skipped)
    for rec, arrays, ab in items:
        name = str(Path(rec["file"]).with_suffix(""))
        out.shapes.append(PredictedShape(name, rec, arrays, ab.active, ab.merged, ab.empty, ab))
        out.empty += int(ab.empty)
    return out, cfg, meta


def labelled_shapes(predictions) -> tuple[list, list]:
    """LabelledShape per predicted shape (the merged cuboids, all stored surface points). -> (shapes, skipped)."""
    from fine2coarse.downstream.cosegmentation import LabelledShape

    shapes, skipped = [], []
    for sh in predictions.shapes:
        a = sh.arrays
        if "surface_labels" not in a or "part_names" not in a or len(a["part_names"]) == 0:
            skipped.append({"source": sh.source, "reason": "no surface_labels / part_names stored"})
            continue
        try:
            shapes.append(LabelledShape(a["surface_points"], a["surface_labels"], a["part_names"], sh.merged,
                                        sh.source))
        except ValueError as e:
            skipped.append({"source": sh.source, "reason": str(e)})
    return shapes, skipped


def refined_part_changes(predictions) -> dict:
    """Over the labelled shapes: refine.part_changes of each shape's kept cuboids before vs after refinement."""
    from fine2coarse.refine import part_changes

    total = {"cuboids": 0, "changed": 0}
    for sh in predictions.shapes:
        ab, a = sh.abstraction, sh.arrays
        if ab is None or ab.predicted is None or "surface_labels" not in a:
            continue
        c = part_changes(ab.predicted, ab.kept, a["surface_points"], a["surface_labels"])
        total = {k: total[k] + c[k] for k in total}
    return total
