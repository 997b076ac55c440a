"""The paper's reconstruction table (Num, CD, IoU per category) with baselines and the merge sweep.

Paper, "Structured Shape Reconstruction" (Table "reconstruction") and the merge ablation (Table
"ablation_merge"). For every test shape of a prepared dataset and every method we compute
metrics.shape_metrics and average per category:

    f2c            the network's cuboids (γ > 0.5), merged at the category's θ_merge
    f2c_unmerged   the same cuboids, not merged (the ablation's "w/o" row)
    f2c_with_surplus  f2c with the surplus cuboids (covering < 1 % of the surface) kept, as the paper
                   counts Num (abstraction.py, step 4); absent with keep_surplus, where f2c keeps them
    f2c_refined    with refine_steps > 0: the cuboids refined on each shape (refine.py), merged at θ_merge;
                   f2c_refined_unmerged alongside
    fixed_count    the network trained with a constant target function (if a checkpoint is given), merged
                   like f2c; fixed_count_unmerged alongside
    single_box, kmeans_obb   baselines.py (kmeans_obb with κ_min clusters of the f2c checkpoint)
    kmeans_obb_same_num      kmeans_obb with as many clusters as f2c has cuboids on that shape (the same Num)
    merge_sweep    f2c merged at θ_merge = 1.0, 1.1, ..., 1.5

The result is `{category: {method: {"num", "cd", "iou"}, "merge_sweep": {"1.0": {...}, ...}}}` with IoU
a fraction in [0, 1] (printed by tables.py). Per-shape rows go to a JSON-lines file beside the table.
Its first line records the settings that determine every row (`row_settings`: the checkpoints' content
hashes, the fixed-count checkpoints', the dataset's path and manifest hash, split, seed, θ_merge,
baselines, device); a rerun with the same settings picks up the shapes already done there (resume), any
difference starts the file again. A file at that path that is not such a per-shape file is never overwritten.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from fine2coarse import baselines
from fine2coarse.abstraction import abstract_batch, keep_at_least_one
from fine2coarse.checkpoints import FIXED_COUNT, list_checkpoints
from fine2coarse.data.corpus import ANY
from fine2coarse.merge import merge_trace
from fine2coarse.metrics import shape_metrics, shape_seed

SWEEP = (1.0, 1.1, 1.2, 1.3, 1.4, 1.5)
METRICS = ("num", "cd", "iou", "fscore", "precision", "recall", "stray", "uncovered")


def sweep_key(theta: float) -> str:
    return f"{theta:.1f}"


# -------------------------------------------------------------------------------------------------
# Checkpoints
class LoadedCheckpoint:
    """A loaded checkpoint and what the table needs from it: category, κ_min, θ_merge, ε_size."""

    def __init__(self, path: str | Path, device: str = "cpu"):
        from fine2coarse.checkpoints import load_model

        self.path = Path(path)
        self.model, self.cfg, self.meta = load_model(self.path, device)
        self.category = self.meta.get("category") or None

    def covers(self, category: str) -> bool:
        """A checkpoint trained on one category scores only that category; one trained on several, or on the "any"
        corpus (every category and the part assemblies, data/corpus.py), all."""
        return self.category in (None, ANY) or self.category == category

    def abstractions(self, shapes: list, **options) -> list:
        """abstraction.abstract_batch of prepared shapes (their surface and volume points, source and frame):
        the one pipeline `abstract` runs too; options go to abstract_batch."""
        inputs = [{k: s[k] for k in ("surface_points", "source", "center", "scale", "up_rotation", "volume_points")
                   if k in s} for s in shapes]
        return abstract_batch(self.model, self.cfg, inputs, **options)

    def signature(self) -> dict:
        """What identifies the checkpoint's results: its content (sha256), not its name or time."""
        from fine2coarse.files import file_hash

        return {"sha256": file_hash(self.path)}


def expand_checkpoints(paths: list) -> tuple[list[Path], list[Path]]:
    """Checkpoint arguments -> (fine-to-coarse checkpoints, schedule=constant ones found in folders).

    A file is taken as given; a folder contributes all its checkpoints, the constant-schedule ones
    as fixed_count candidates."""
    f2c, fixed = [], []
    for p in paths:
        p = Path(p)
        if p.is_dir():
            found = list_checkpoints(p)
            if not found:
                raise FileNotFoundError(f"{p}: no fine2coarse checkpoints (*.pt) in this folder")
            f2c += [c.path for c in found if c.schedule != FIXED_COUNT]
            fixed += [c.path for c in found if c.schedule == FIXED_COUNT]
        else:
            f2c.append(p)
    return f2c, fixed


def find_fixed_count(loaded: LoadedCheckpoint) -> Path | None:
    """The fixed-count baseline of `loaded`'s category beside its checkpoint, if any (checkpoints.find_fixed_count:
    a schedule=constant *.pt in the same folder or RUN/checkpoint.pt of a sibling run; several: the name decides
    or ValueError)."""
    from fine2coarse.checkpoints import find_fixed_count as beside

    return beside(loaded.path, loaded.category)


# -------------------------------------------------------------------------------------------------
# One shape
def score_shape(
    shape: dict,
    f2c_set,
    cfg,
    category: str,
    seed: int,
    fixed_set=None,
    with_baselines: bool = True,
    merge_threshold: float | None = None,
    refined=None,
    with_surplus=None,
) -> dict:
    """{method: {"num", "cd", "iou"}} and {"merge_sweep": {θ: {...}}} of one shape.

    refined: the refined cuboids (abstraction.Abstraction.kept with refinement), scored as f2c_refined
    (merged at θ_merge) and f2c_refined_unmerged; with_surplus: the cuboids before the surplus ones were
    discarded (Abstraction.existing), scored as f2c_with_surplus (merged at θ_merge, the paper's count)."""
    s = shape_seed(seed, shape.get("source", ""))
    theta = cfg.merge_threshold_for(category) if merge_threshold is None else float(merge_threshold)
    cache: dict = {}

    def score(cuboids) -> dict:
        key = (tuple(cuboids.ancestors), cuboids.half_size.tobytes(), cuboids.translation.tobytes())
        if key not in cache:
            cache[key] = shape_metrics(cuboids, shape, seed=s)
        return cache[key]

    out: dict = {}
    f2c_set, empty = keep_at_least_one(f2c_set)
    if fixed_set is not None:
        fixed_set, fixed_empty = keep_at_least_one(fixed_set)
        empty = empty or fixed_empty
    if empty:
        out["empty"] = True
    def at(trace, t: float):  # θ_merge <= 0: no merging, as in abstraction.abstract_batch
        return trace.at(t) if t > 0 else trace.initial

    low = min(min(SWEEP), theta) if theta > 0 else min(SWEEP)
    trace = merge_trace(f2c_set, low, cfg.eps_size)
    out["f2c"] = score(at(trace, theta))
    out["f2c_unmerged"] = score(trace.initial)
    out["merge_sweep"] = {sweep_key(t): score(trace.at(t)) for t in SWEEP}
    stop = theta if theta > 0 else float(np.finfo(np.float64).max)  # a trace with no merge
    if with_surplus is not None:
        out["f2c_with_surplus"] = score(at(merge_trace(keep_at_least_one(with_surplus)[0], stop, cfg.eps_size), theta))
    if refined is not None:
        rtrace = merge_trace(keep_at_least_one(refined)[0], stop, cfg.eps_size)
        out["f2c_refined"] = score(at(rtrace, theta))
        out["f2c_refined_unmerged"] = score(rtrace.initial)
    if fixed_set is not None:
        ftrace = merge_trace(fixed_set, stop, cfg.eps_size)
        out["fixed_count"] = score(at(ftrace, theta))
        out["fixed_count_unmerged"] = score(ftrace.initial)
    if with_baselines:
        cache.clear()
        out["single_box"] = shape_metrics(baselines.single_box(shape), shape, seed=s)
        out["kmeans_obb"] = shape_metrics(baselines.kmeans_obb(shape, cfg.kappa_min_for(category), seed=s), shape,
                                          seed=s)
        # k-means at the count f2c gave this shape (the same count, per shape): kmeans_obb above keeps κ_min boxes,
        # more than f2c keeps once the surplus cuboids are discarded.
        out["kmeans_obb_same_num"] = shape_metrics(baselines.kmeans_obb(shape, round(out["f2c"]["num"]), seed=s),
                                                   shape, seed=s)
    return out


# -------------------------------------------------------------------------------------------------
# The table
def aggregate(rows: list[dict]) -> dict:
    """Per-shape rows {"category", "source", "methods"} -> the table {category: {method: means}}."""
    table: dict = {}
    by_cat: dict = {}
    for row in rows:
        by_cat.setdefault(row["category"], []).append(row["methods"])
    for cat, shapes in sorted(by_cat.items()):
        entry: dict = {}
        methods = sorted({m for s in shapes for m in s if m not in ("merge_sweep", "empty")})
        for m in methods:
            entry[m] = _means([s[m] for s in shapes if m in s])
        sweeps = [s["merge_sweep"] for s in shapes if "merge_sweep" in s]
        if sweeps:
            entry["merge_sweep"] = {t: _means([sw[t] for sw in sweeps]) for t in sweeps[0]}
        table[cat] = entry
    return table


def _means(vals: list[dict]) -> dict:
    """The mean of every metric over shapes, and stray_shapes: the share of shapes with a stray cuboid."""
    out = {k: float(np.mean([v[k] for v in vals])) for k in METRICS}
    out["stray_shapes"] = float(np.mean([v["stray"] > 0 for v in vals]))
    return out


ROWS_FORMAT = 4  # the per-shape file's layout; a change of the metrics' definitions bumps it


def row_settings(predictors, fixed, data, options: dict) -> dict:
    """Everything that determines a per-shape row, as a dict written on the first line of the per-shape file.

    A new option that changes results (e.g. a number of refinement steps) adds an entry to `options`.
    """
    from fine2coarse.files import file_hash

    data = Path(data)
    return {
        "format": ROWS_FORMAT,
        "checkpoints": [p.signature() for p in predictors],
        "fixed_count": [p.signature() for p in fixed],
        "data": {"path": str(data.resolve()), "manifest_sha256": file_hash(data / "manifest.csv")},
        **options,
    }


class ForeignFile(ValueError):
    """A file at the per-shape path that `evaluate` did not write."""


def read_rows(path: str | Path) -> tuple[dict | None, list[dict]]:
    """(settings, per-shape rows) of a per-shape JSON-lines file written by `evaluate`; (None, []) when there
    is none. A torn last line (a killed run) is skipped. Raises ForeignFile for a file that is not ours."""
    from fine2coarse.files import read_jsonl

    path = Path(path)
    if not path.is_file() or path.stat().st_size == 0:
        return None, []
    with open(path, "rb") as f:
        first = f.readline()
    try:
        head = json.loads(first)
    except (json.JSONDecodeError, UnicodeDecodeError):
        head = None
    if not isinstance(head, dict) or not ("fine2coarse_per_shape" in head or "signature" in head):
        raise ForeignFile(f"{path}: exists and is not a per-shape file of `fine2coarse evaluate`; "
                          "expected a new path for --per-shape (or remove that file)")
    rows = [r for r in read_jsonl(path)[1:] if isinstance(r, dict) and {"category", "source", "methods"} <= set(r)]
    return head.get("fine2coarse_per_shape"), rows


def evaluate(
    checkpoints: list,
    data: str | Path,
    split: str = "test",
    with_baselines: bool = True,
    fixed_count: list | None = None,
    categories: list | None = None,
    limit: int | None = None,
    seed: int = 0,
    merge_threshold: float | None = None,
    device: str = "cpu",
    rows_path: str | Path | None = None,
    progress: bool = True,
    refine_steps: int = 0,
    keep_surplus: bool = False,
) -> tuple[dict, list[dict]]:
    """Score every shape of `split` ('train', 'test' or 'all') with every method. -> (table, per-shape rows).

    checkpoints: fine-to-coarse checkpoints (one per category, or one for several) or folders of them;
    fixed_count: checkpoints trained with schedule=constant (matched by category; None: look beside each
    checkpoint when with_baselines). rows_path: the per-shape JSON-lines file (resumed when its `row_settings` match).
    refine_steps > 0 adds f2c_refined (refine.py); keep_surplus keeps the cuboids that cover no part
    (abstraction.py, step 4); without it f2c_with_surplus reports the paper's count beside f2c.
    """
    from tqdm.auto import tqdm

    checkpoints, fixed_in_folders = expand_checkpoints(checkpoints)
    predictors = [LoadedCheckpoint(p, device) for p in checkpoints]
    if not predictors:
        raise ValueError("evaluate: give at least one checkpoint")
    named_fixed = list(fixed_count or [])  # given by the caller: checked for their schedule and category below
    if fixed_count is None and fixed_in_folders:
        fixed_count = fixed_in_folders
    from fine2coarse.data.dataset import PreparedDataset

    if fixed_count is None and with_baselines:
        fixed_count = [f for f in (find_fixed_count(p) for p in predictors) if f is not None]
    fixed = [LoadedCheckpoint(p, device) for p in (fixed_count or [])]
    ds = PreparedDataset(data)
    if split not in ("train", "test", "all"):
        raise ValueError(f"evaluate: split {split!r}: expected 'train', 'test' or 'all'")
    records = ds.records(split=None if split == "all" else split)
    if not records:
        raise ValueError(f"{data}: no usable shapes in split '{split}'")
    cats = sorted({r["category"] for r in records})
    if categories:
        missing = sorted(set(categories) - set(cats))
        if missing:
            raise ValueError(f"{data}: split '{split}' has no shapes of category {missing}; it has {cats}")
        cats = [c for c in cats if c in categories]
    check_fixed_count([f for f in fixed if f.path in map(Path, named_fixed)], cats)
    from fine2coarse.checkpoints import resolve_device
    from fine2coarse.refine import settings as refine_settings

    settings = row_settings(predictors, fixed, data, dict(
        split=split, baselines=with_baselines, seed=seed, merge_threshold=merge_threshold,
        refine_steps=refine_steps, keep_surplus=keep_surplus, device=resolve_device(device).type,
        **({"refine_settings": refine_settings()} if refine_steps else {})))
    done: dict = {}
    if rows_path is not None:
        from fine2coarse.files import write_jsonl

        old_settings, old_rows = read_rows(rows_path)
        if old_settings == settings:  # a row stands for the shape file it read: its content, not its name
            digests = {(r["category"], _source(r)): shape_digest(ds, r) for r in records}
            done = {(r["category"], r["source"]): r for r in old_rows
                    if r.get("npz_sha256") is not None and r.get("npz_sha256") == digests.get((r["category"],
                                                                                               r["source"]))}
        elif old_settings is not None and old_rows:
            changed = sorted(k for k in set(settings) | set(old_settings) if settings.get(k) != old_settings.get(k))
            print(f"evaluate: {rows_path} was made with other settings ({', '.join(changed)}); scoring again")
        rows_path = Path(rows_path)
        # rewritten atomically: drops a torn last line and the rows of other settings
        write_jsonl(rows_path, [{"fine2coarse_per_shape": settings}, *done.values()])
    rows: list[dict] = []
    for cat in cats:
        # a network of the category itself before one that covers it among others (a folder with chair.pt and any.pt
        # scores chairs with chair.pt), and the fixed-count network of the same kind as the one chosen
        f2c = sorted((p for p in predictors if p.covers(cat)), key=lambda p: p.category != cat)
        if not f2c:
            print(f"evaluate: no checkpoint covers category '{cat}'; skipped")
            continue
        pred = f2c[0]
        fc = next((p for p in sorted(fixed, key=lambda p: p.category != pred.category) if p.covers(cat)), None)
        recs = [r for r in records if r["category"] == cat][: limit or None]
        todo = [r for r in recs if (cat, _source(r)) not in done]
        bar = tqdm(total=len(todo), desc=f"evaluate {cat}", disable=not progress or not todo)
        for start in range(0, len(todo), 16):
            chunk, shapes = [], []
            for rec in todo[start : start + 16]:
                try:
                    shape = ds.load(rec)
                    if "surface_points" not in shape:
                        raise ValueError(f"{ds.path(rec)}: no surface_points stored")
                except (ValueError, OSError, KeyError) as e:
                    _skip(rec, e)
                    bar.update(1)
                    continue
                shape.setdefault("source", _source(rec))
                rec = {**rec, "npz_sha256": shape_digest(ds, rec)}
                chunk.append(rec)
                shapes.append(shape)
            if not shapes:
                continue
            # one prediction per shape: with refinement, Abstraction.predicted is the network's kept cuboids and
            # Abstraction.kept the refined ones, refined on every point of the shape as `abstract --refine` does
            common = dict(merge_threshold=0, keep_surplus=keep_surplus,
                          subset_seeds=[shape_seed(seed, _source(r)) for r in chunk])
            sets = pred.abstractions(shapes, refine_steps=refine_steps, progress=progress and refine_steps > 0,
                                     **common)
            fsets = fc.abstractions(shapes, **common) if fc is not None else [None] * len(shapes)
            for rec, shape, ab, fs in zip(chunk, shapes, sets, fsets):
                try:
                    network = ab.predicted if refine_steps else ab.kept
                    methods = score_shape(shape, network, pred.cfg, cat, seed, fs.kept if fs else None, with_baselines,
                                          merge_threshold, refined=ab.kept if refine_steps else None,
                                          with_surplus=None if keep_surplus else ab.existing)
                    if ab.empty or (fs is not None and fs.empty):
                        methods["empty"] = True
                except ValueError as e:
                    _skip(rec, e)
                    bar.update(1)
                    continue
                row = {"category": cat, "source": _source(rec), "npz_sha256": rec["npz_sha256"], "methods": methods}
                done[(cat, row["source"])] = row
                if rows_path is not None:
                    with open(rows_path, "a") as f:
                        f.write(json.dumps(row) + "\n")
                bar.update(1)
        bar.close()
        # the rows of exactly the shapes asked for, in manifest order (never rows of other shapes)
        rows += [done[(cat, _source(r))] for r in recs if (cat, _source(r)) in done]
    return aggregate(rows), rows


def shape_digest(ds, rec: dict) -> str | None:
    """sha256 of a record's shape file (None when it cannot be read): what keys its per-shape row."""
    from fine2coarse.files import file_hash

    try:
        return file_hash(ds.path(rec))
    except OSError:
        return None


def check_fixed_count(fixed: list, categories: list) -> None:
    """The fixed-count checkpoints a caller named: each a fixed-count network (schedule constant) of a scored
    category, else ValueError saying what it found."""
    from fine2coarse.checkpoints import FIXED_COUNT, checkpoint_info

    for f in fixed:
        kind = checkpoint_info(f.path).schedule
        if kind != FIXED_COUNT:
            raise ValueError(f"--fixed-count {f.path}: a network trained with schedule {kind!r}, expected a "
                             f"fixed-count one (schedule {FIXED_COUNT!r}); give it as --checkpoint instead")
        if not any(f.covers(c) for c in categories):
            raise ValueError(f"--fixed-count {f.path}: trained on {f.category!r}, the shapes scored are of "
                             f"{categories}; expected a fixed-count checkpoint of one of them")


def _skip(rec: dict, err: Exception) -> None:
    name, text = _source(rec), str(err)
    print(f"evaluate: skipped {name}: {text}" if name not in text else f"evaluate: skipped: {text}")


def _source(rec: dict) -> str:
    return str(rec.get("source") or rec.get("file"))
