"""folds.py
--------
K-fold cross-validation of a prepared dataset: every shape is a test shape once.

A collection of a few dozen shapes has a test split of a handful (`prepare`'s 4:1 split: 9 of 44 real chairs),
and one odd test shape can decide a comparison. With K folds each shape of a category is put in one fold; fold k's
*view* is a dataset folder whose test split is fold k and whose training split is every other fold, so training
on view k and scoring its test split, for k = 0 .. K-1, scores every shape once by a network that never saw it::

    >>> from fine2coarse.data.folds import fold_view
    >>> view = fold_view("REAL/chair", "CV/chair/fold0", fold=0, folds=5)   # a dataset folder
    >>> # fine2coarse train --data CV/chair/fold0 ...; fine2coarse evaluate --data CV/chair/fold0 --split test

The folds are drawn like `prepare.assign_splits`, from `prepare.seeded_order` (per category the ok rows sorted by
source and permuted with `seed`): the shape of rank r goes to fold r mod K (fold sizes differ by at most one).

DECISION: a view is a dataset folder of its own (manifest.csv with the new split column, and the shapes' npz files
hard-linked, copied where the file system cannot link), so `train`, `evaluate` and every other command read it
unchanged; a manifest names files inside its own folder (`dataset.PreparedDataset` refuses paths that leave it),
so links to the original folder by path would be refused. A view is a pure function of the original manifest and
(fold, folds, seed): writing it again over an old one gives the same folder, with the files of shapes that
changed linked again.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from fine2coarse.files import temporary_path

from .dataset import PreparedDataset
from .prepare import seeded_order, write_manifest


def assign_folds(rows: list[dict], folds: int, seed: int = 0, category: str | None = None) -> dict[str, int]:
    """Fold index (0 .. folds-1) of every ok row (of `category` only, when given), by its `source`: per category
    the ok rows sorted by source are permuted with `seed` and rank r goes to fold r mod `folds`. A category with
    fewer ok rows than `folds` is an error naming it (some fold would test nothing)."""
    if int(folds) < 2:
        raise ValueError(f"folds={folds}: expected at least 2")
    order = seeded_order([r for r in rows if category in (None, r["category"])], seed, folds)
    if category is not None and category not in order:
        raise ValueError(f"category {category!r} has no ok shapes")
    out = {}
    for cat, group in order.items():
        if len(group) < folds:
            raise ValueError(f"category {cat!r} has {len(group)} ok shapes, fewer than folds={folds}")
        for rank, r in enumerate(group):
            out[r["source"]] = rank % folds
    return out


def _same_file(a: Path, b: Path) -> bool:
    try:
        if os.path.samefile(a, b):
            return True
        sa, sb = a.stat(), b.stat()
        return sa.st_size == sb.st_size and sa.st_mtime_ns == sb.st_mtime_ns  # a copy made by copy2
    except OSError:
        return False


def fold_view(data, out, fold: int, folds: int, seed: int = 0, category: str | None = None) -> Path:
    """Write fold `fold` of `folds` of the prepared dataset `data` to the dataset folder `out` (module
    docstring): its manifest.csv is `data`'s with split = 'test' for the shapes of that fold and 'train' for the
    other ok shapes (with `category`, only that category's shapes are dealt into folds; the others keep their
    split); the ok shapes' files are hard-linked (or copied) into `out` under the same relative names. Returns
    `out`."""
    if not 0 <= int(fold) < int(folds):
        raise ValueError(f"fold={fold}: expected 0 <= fold < folds={folds}")
    src = PreparedDataset(data)
    out = Path(out)
    if out.resolve() == src.root.resolve():
        raise ValueError(f"{out}: a fold view cannot be written over its own dataset")
    of = assign_folds(src.rows, folds, seed, category)
    rows = [dict(r) for r in src.rows]
    for r in rows:
        if r["status"] == "ok":
            if r["source"] in of:
                r["split"] = "test" if of[r["source"]] == fold else "train"
            a, b = src.root / r["file"], out / r["file"]
            if not _same_file(a, b):
                b.parent.mkdir(parents=True, exist_ok=True)
                tmp = temporary_path(b)  # never a name a user's file has
                try:
                    os.link(a, tmp)
                except OSError:
                    shutil.copy2(a, tmp)
                os.replace(tmp, b)
    write_manifest(out / "manifest.csv", rows)
    return out
