"""Fine-to-coarse against the fixed-count baseline on a prepared collection, over several training seeds.

    python scripts/compare_schedules.py --data REAL/CAT --category CAT --out OUT
                                        [--checkpoints data_samples/checkpoints] [--seeds 0 1 2] [--steps 1000]
                                        [--from-scratch] [--folds K] [--picture] [--set key=value ...]
                                        [--no-progress]

One fine-tuning run decides little (seeds move a run by several IoU points). For each category and seed this
fine-tunes both shipped networks (CHECKPOINTS/CAT.pt and CAT_fixed_count.pt) on DATA's training split with the
recipe of docs/training.md (`fine2coarse train --config cpu --init CKPT --category CAT --set threads=1
schedule=constant steps=STEPS warmup_steps=10 seed=S`), scores the two on the test split (`fine2coarse evaluate
--baselines`) and the shipped pair once. OUT/summary.json holds per category the shipped row, one row per seed
(Num, CD, IoU of f2c, fixed_count and k-means + OBB at the f2c count), their mean and sample standard deviation,
and the mean of the per-seed differences f2c - fixed_count.

--from-scratch trains both schedules from a random initialisation instead (the cpu preset, default 4000 steps; the
fixed-count run adds schedule=constant), the paper's own comparison: its claim that falling from many cuboids to few
"overcomes local minima introduced through suboptimal initialization" shows in the spread and the worst seed. A run
that diverges is recorded as such and left out of the spread. Each seed also records how both runs fitted their
training shapes along the way (`fit`: L_rec at 10 / 20 / 30 / 50 / 100 % of the steps, diagnostics.fit_along).

--folds K cross-validates instead (fine2coarse.data.folds): for every fold and seed both networks train on the other
K-1 folds and are scored on it, so every shape is scored once per seed by networks that never saw it. A seed's
score (`pooled`) is the mean over every shape; the spread is over the seeds, `fold_spread` over the fold rows. The
shipped pair is scored on every shape. Fold views live in OUT/CAT/fold{k}/data (drawn per shape, as prepare's split).

--picture draws the first 8 test shapes above the cuboids of each scored seed's two networks (OUT/CAT/seeds.png): a
mean over seeds can hide one run that fell into a different layout.

Runs live in OUT/CAT/{f2c,fixed_count}_sS/ (--folds: ..._fK_sS/) and resume, as do the per-shape scores; a folder
of runs with other settings (OUT/CAT/settings.json: data, checkpoint hashes, steps, folds, overrides) is refused.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import fine2coarse  # noqa: E402, F401, I001  (before torch: OpenMP threads wait passively, fine2coarse/threads.py)

from fine2coarse.checkpoints import FIXED_COUNT, FIXED_COUNT_SUFFIX  # noqa: E402
from fine2coarse.config import preset  # noqa: E402
from fine2coarse.data.folds import fold_view  # noqa: E402
from fine2coarse.diagnostics import FIT_AT, fit_along  # noqa: E402
from fine2coarse.evaluate import aggregate, evaluate  # noqa: E402
from fine2coarse.files import atomic_write_text, file_hash  # noqa: E402
from fine2coarse.train import TrainingDiverged, read_log, train, with_architecture_of  # noqa: E402

NETWORKS = {"f2c": "", "fixed_count": FIXED_COUNT_SUFFIX}  # run name -> file-name suffix of the shipped network
FINE_TUNE = [f"schedule={FIXED_COUNT}", "warmup_steps=10"]  # the fine-tuning recipe (docs/training.md)
SCRATCH = {"f2c": [], "fixed_count": [f"schedule={FIXED_COUNT}"]}  # --from-scratch: the preset's Gamma, or kappa_min
SCRATCH_STEPS = 4000  # the cpu preset's budget (config.py), the runs from scratch of docs/results.md
# DECISION: 1000 fine-tuning steps (evidence: docs/results.md#fine-tuning-budget-and-learning-rate).
FINE_TUNE_STEPS = 1000
METHODS = ("f2c", "fixed_count", "kmeans_obb_same_num")
METRICS = ("num", "cd", "iou")


def run_config(name: str, steps: int, seed: int, extra: list[str], from_scratch: bool = False):
    """The cpu preset for network `name`: the fine-tuning recipe (or, from scratch, the network's schedule),
    `steps` steps, seed `seed`, then the user's overrides."""
    recipe = SCRATCH[name] if from_scratch else FINE_TUNE
    return preset("cpu").override(["threads=1", *recipe, f"steps={steps}", f"seed={seed}", *extra])


def score(f2c: Path, fixed: Path, data: Path, category: str, rows: Path, progress: bool,
          split: str = "test") -> tuple[dict, list]:
    """(Num / CD / IoU of f2c, fixed_count and k-means + OBB at the f2c count on DATA's `split`, the per-shape rows)."""
    table, per_shape = evaluate([f2c], data, split=split, with_baselines=True, fixed_count=[fixed],
                                categories=[category], rows_path=rows, progress=progress)
    return means(table[category]), per_shape


def means(entry: dict) -> dict:
    """The METHODS x METRICS part of one category's table entry."""
    return {m: {k: entry[m][k] for k in METRICS} for m in METHODS}


def run_fit(run: Path, cfg) -> list[dict]:
    """diagnostics.fit_along of the training run in folder `run` (its log.jsonl), errors naming the run."""
    try:
        return fit_along(read_log(run), cfg)
    except ValueError as e:
        raise ValueError(f"{run}: {e}") from None


def spread(rows: list[dict]) -> dict:
    """Mean and sample standard deviation (0 for one row) over `rows` of every method's metrics, and of the
    per-row difference of IoU f2c - fixed_count."""
    out = {}
    for m in METHODS:
        out[m] = {}
        for k in METRICS:
            v = [r[m][k] for r in rows]
            out[m][k] = {"mean": statistics.fmean(v), "sd": statistics.stdev(v) if len(v) > 1 else 0.0}
    d = [r["f2c"]["iou"] - r["fixed_count"]["iou"] for r in rows]
    out["iou_f2c_minus_fixed"] = {"mean": statistics.fmean(d), "sd": statistics.stdev(d) if len(d) > 1 else 0.0,
                                  "f2c_ahead": sum(x > 0 for x in d), "seeds": len(d)}  # rows: seeds, or folds x seeds
    if all("fit" in r for r in rows):  # the fit along the runs: mean count and L_rec at each fraction
        out["fit"] = {name: [{"at": points[0]["at"], "count": statistics.fmean(p["count"] for p in points),
                              "rec": statistics.fmean(p["rec"] for p in points)}
                             for points in zip(*(r["fit"][name] for r in rows))] for name in NETWORKS}
    return out


def compare(category: str, data: Path, checkpoints: Path, out: Path, seeds: list[int], steps: int,
            extra: list[str], progress: bool, from_scratch: bool = False, folds: int | None = None) -> dict:
    """The shipped row (not --from-scratch), one row per seed (with `folds`, per fold and seed) and their spread
    for one category (module docstring)."""
    shipped = {name: checkpoints / f"{category}{suffix}.pt" for name, suffix in NETWORKS.items()}
    if not from_scratch:
        for p in shipped.values():
            if not p.is_file():
                raise FileNotFoundError(f"{p}: no shipped checkpoint (expected {category}.pt and "
                                        f"{category}{FIXED_COUNT_SUFFIX}.pt in {checkpoints})")
    here = out / category
    here.mkdir(parents=True, exist_ok=True)
    settings = {"data": str(Path(data).resolve()), "steps": steps, "set": list(extra)}
    if from_scratch:
        settings["from_scratch"] = True
    else:
        settings["checkpoints"] = {k: {"path": str(v.resolve()), "sha256": file_hash(v)} for k, v in shipped.items()}
    if folds:
        settings["folds"] = folds
    held = here / "settings.json"
    if held.is_file() and json.loads(held.read_text()) != settings:
        raise ValueError(f"{here} holds runs of other settings ({held}); choose another --out")
    atomic_write_text(held, json.dumps(settings, indent=1) + "\n")
    result = {"seeds": {}}
    if not from_scratch:  # with folds every shape is scored once, so the shipped pair is scored on every shape
        result["shipped"], _ = score(shipped["f2c"], shipped["fixed_count"], data, category,
                                     here / "shipped.per_shape.jsonl", progress, split="all" if folds else "test")
    # (label, dataset, run-name tag): DATA's own split, or one fold view per fold
    splits = [("", Path(data), "")] if not folds else [
        (f"f{k}", fold_view(data, here / f"fold{k}" / "data", k, folds, category=category), f"_f{k}")
        for k in range(folds)]
    pooled = {s: [] for s in seeds}  # with folds: every fold's per-shape rows of seed s
    for label, view, tag in splits:
        for s in seeds:
            name_s = f"{label}s{s}"  # the per-shape file's name: sS, or fKsS with folds
            key = name_s if label else str(s)
            what_run = f"{category} fold {label[1:]} seed {s}" if label else f"{category} seed {s}"
            runs = {name: here / f"{name}{tag}_s{s}" for name in NETWORKS}
            cfgs = {name: run_config(name, steps, s, extra, from_scratch) for name in NETWORKS}
            if not from_scratch:  # each network's shape (kappa_max, width, ...) from its own file
                cfgs = {name: with_architecture_of(c, shipped[name], extra) for name, c in cfgs.items()}
            diverged = []
            for name, run in runs.items():
                init = None if from_scratch else shipped[name]
                what = "from scratch" if init is None else f"fine-tune {init.name}"
                print(f"{what_run}: {name} {what} -> {run}")
                try:
                    train(cfgs[name], run, data=view, category=category, resume=(run / "checkpoint.pt").is_file(),
                          progress=progress, init=init)
                except TrainingDiverged as e:
                    if not from_scratch:
                        raise
                    print(f"{what_run}: {name} diverged ({e})")
                    diverged.append(name)
            if diverged:
                result["seeds"][key] = {"diverged": diverged}
                pooled.pop(s, None)  # a seed with a diverged fold has no score over every shape
                continue
            row, per_shape = score(runs["f2c"] / "checkpoint.pt", runs["fixed_count"] / "checkpoint.pt", view,
                                   category, here / f"{name_s}.per_shape.jsonl", progress)
            if s in pooled:
                pooled[s] += per_shape
            # how each run fitted its training shapes along the way, with how many cuboids (diagnostics.fit_along)
            row["fit"] = {name: run_fit(run, cfgs[name]) for name, run in runs.items()}
            row["runs"] = {name: str(run) for name, run in runs.items()}
            if label:
                row["data"] = str(view)
            result["seeds"][key] = row
    scored = [row for row in result["seeds"].values() if "diverged" not in row]
    if not folds:
        result["spread"] = spread(scored) if scored else None
        return result
    # The cross-validated score of a seed: the mean over every shape, each scored by the fold that held it out
    # (not the mean of the fold means: the folds differ by up to one shape). The spread is over these, one per seed;
    # fold_spread is over the fold rows (how often f2c led a fold).
    result["pooled"] = {str(s): means(aggregate(rows)[category]) for s, rows in pooled.items()}
    result["spread"] = spread(list(result["pooled"].values())) if result["pooled"] else None
    result["fold_spread"] = spread(scored) if scored else None
    return result


def picture(category: str, data: Path, out: Path, result: dict, shapes: int = 8) -> Path:
    """OUT/CAT/seeds.png: the first `shapes` test shapes above each scored seed's f2c and fixed_count cuboids
    (with --folds, the test shapes of the first fold)."""
    from fine2coarse.abstraction import abstract_dataset
    from fine2coarse.checkpoints import load_model
    from fine2coarse.demo import side_by_side_png

    columns, first = None, None
    for s, row in result["seeds"].items():
        if "diverged" in row:
            continue
        if first is None:
            first = row.get("data", str(data))
        if row.get("data", str(data)) != first:  # with folds: the seeds of the first fold (its test shapes)
            continue
        for name in NETWORKS:
            run = Path(row["runs"][name]) if "runs" in row else out / category / f"{name}_s{s}"
            model, cfg, _ = load_model(run / "checkpoint.pt")
            items, _ = abstract_dataset(model, cfg, Path(first), split="test", category=category, progress=False)
            items = items[:shapes]
            if columns is None:
                columns = [(Path(rec["source"]).stem, arrays, None, []) for rec, arrays, _ in items]
            for column, (_, _, a) in zip(columns, items):
                column[3].append((f"{name} s{s}: ", a.merged))
    if columns is None:
        raise ValueError(f"{category}: no scored seed to draw")
    return side_by_side_png(columns, out / category / "seeds.png", tile=(220, 240))


def report(category: str, r: dict) -> str:
    """The category's rows as a small text table (IoU %, Num in brackets)."""
    def cell(m):
        return f"{100 * m['iou']:5.1f} ({m['num']:.2f})"
    where = "over the folds (shipped: every shape)" if r.get("folds") else "on the test split"
    lines = [f"{category}: IoU % (Num) {where}",
             "  run        f2c            fixed_count    k-means same count"]
    if "shipped" in r:
        lines.append("  shipped    " + "  ".join(cell(r["shipped"][m]) for m in METHODS))
    for s, row in r["seeds"].items():
        name = f"seed {s:<5}" if s.isdigit() else f"{s:<10}"  # fNsS: fold N, seed S
        if "diverged" in row:
            lines.append(f"  {name} diverged: {', '.join(row['diverged'])}")
        else:
            lines.append(f"  {name} " + "  ".join(cell(row[m]) for m in METHODS))
    for s, row in (r.get("pooled") or {}).items():
        lines.append(f"  all s{s:<6} " + "  ".join(cell(row[m]) for m in METHODS) + "   (every shape, its fold)")
    sp = r["spread"]
    if sp is None:
        return "\n".join(lines + ["  no seed was scored"])
    lines.append("  mean       " + "  ".join(f"{100 * sp[m]['iou']['mean']:5.1f} +- {100 * sp[m]['iou']['sd']:.1f}"
                                          for m in METHODS))
    d = sp["iou_f2c_minus_fixed"]
    lines.append(f"  f2c - fixed_count: {100 * d['mean']:+.1f} +- {100 * d['sd']:.1f} points; f2c ahead in "
                 f"{d['f2c_ahead']} of {d['seeds']} seeds")
    if r.get("fold_spread"):
        fd = r["fold_spread"]["iou_f2c_minus_fixed"]
        lines.append(f"  per fold: f2c - fixed_count {100 * fd['mean']:+.1f} +- {100 * fd['sd']:.1f}; f2c ahead in "
                     f"{fd['f2c_ahead']} of {fd['seeds']} folds x seeds")
        sp = r["fold_spread"]  # the fit along the runs: over every run
    if "fit" in sp:
        lines.append("  fit of the training shapes, L_rec (count), at " + " / ".join(f"{100 * q:.0f}" for q in FIT_AT)
                     + f" % of the steps, mean over {'the runs' if r.get('folds') else 'seeds'}:")
        for name, points in sp["fit"].items():
            lines.append(f"  {name:<13}" + "  ".join(f"{p['rec']:.4f} ({p['count']:.0f})" for p in points))
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", required=True, help="a prepared dataset (fine2coarse prepare) with a test split")
    p.add_argument("--category", nargs="+", required=True)
    p.add_argument("--out", required=True, help="folder of the runs, the per-shape scores and summary.json")
    p.add_argument("--checkpoints", default=str(ROOT / "data_samples" / "checkpoints"),
                   help="folder with CAT.pt and CAT_fixed_count.pt (default: the shipped ones)")
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    p.add_argument("--steps", type=int, default=None,
                   help=f"steps per run (default: {FINE_TUNE_STEPS} fine-tuning, {SCRATCH_STEPS} with --from-scratch)")
    p.add_argument("--from-scratch", action="store_true",
                   help="train both schedules from a random initialisation instead of fine-tuning the checkpoints")
    p.add_argument("--folds", type=int, default=None, metavar="K",
                   help="K-fold cross-validation over every shape of the category instead of DATA's test split")
    p.add_argument("--picture", action="store_true", help="draw OUT/CAT/seeds.png (test shapes, every seed's cuboids)")
    p.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="more overrides of the cpu preset")
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    if args.steps is None:
        args.steps = SCRATCH_STEPS if args.from_scratch else FINE_TUNE_STEPS
    if args.steps < 1 or not args.seeds:
        p.error("--steps must be >= 1 and --seeds must name at least one seed")
    if args.folds is not None and args.folds < 2:
        p.error(f"--folds {args.folds}: expected at least 2")
    data, out = Path(args.data), Path(args.out)
    summary_path = out / "summary.json"
    for category in args.category:
        try:
            r = compare(category, data, Path(args.checkpoints), out, args.seeds, args.steps, args.set,
                        not args.no_progress, from_scratch=args.from_scratch, folds=args.folds)
        except (FileNotFoundError, ValueError, TrainingDiverged) as e:
            print(f"compare_schedules: {category}: {e}", file=sys.stderr)
            return 2
        # read again just before writing: a run of another category into the same OUT may have written its entry
        summary = json.loads(summary_path.read_text()) if summary_path.is_file() else {}
        summary[category] = {"steps": args.steps, "set": args.set, "from_scratch": args.from_scratch,
                             "folds": args.folds, **r}
        atomic_write_text(summary_path, json.dumps(summary, indent=1) + "\n")
        print(report(category, summary[category]))
        if args.picture:
            try:
                print(f"{category}: picture {picture(category, data, out, r)}")
            except ValueError as e:
                print(f"compare_schedules: {e}", file=sys.stderr)
                return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
