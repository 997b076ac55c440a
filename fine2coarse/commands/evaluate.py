"""`fine2coarse evaluate`: the paper's reconstruction table (Num, CD, IoU) with baselines and the merge sweep.

    fine2coarse evaluate --checkpoint CKPT --data DATASET --split test --out metrics.json [--baselines]

A rerun with the same checkpoints (by content), dataset (path and manifest), split, seed, theta_merge and
baselines resumes from the per-shape file; any other settings score every shape again. The folders of
--out and --per-shape are locked while it runs (another process writing there stops at once).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from fine2coarse.commands import finite_float, output_file, refine_steps, seed_int


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--checkpoint", required=True, nargs="+", metavar="CKPT",
                   help="fine-to-coarse checkpoint(s): one per category, one trained on several, or a folder of them "
                        "(whose schedule=constant checkpoints become the fixed_count baseline)")
    p.add_argument("--data", required=True, metavar="DATASET", help="a prepared dataset (fine2coarse prepare)")
    p.add_argument("--split", default="test", choices=("train", "test", "all"),
                   help="which split to score (default: test); all: every shape, for checkpoints trained on none of "
                        "them (the shipped ones on a collection of your own)")
    p.add_argument("--out", default="metrics.json", help="the table as JSON (default: metrics.json)")
    p.add_argument("--baselines", action="store_true",
                   help="also score single_box, kmeans_obb and fixed_count (a schedule=constant checkpoint)")
    p.add_argument("--fixed-count", nargs="+", metavar="CKPT",
                   help="fixed_count checkpoint(s) (default with --baselines: one trained with schedule=constant "
                        "beside each --checkpoint, if there is one)")
    p.add_argument("--category", nargs="+", help="only these categories")
    p.add_argument("--merge-threshold", type=finite_float, help="theta_merge for f2c (default: the category's)")
    p.add_argument("--limit", type=int, help="at most this many shapes per category")
    p.add_argument("--seed", type=seed_int, default=0, help="seed of every sampling step (default: 0)")
    p.add_argument("--device", default="cpu", choices=("auto", "cpu", "cuda"), help="where the network runs")
    p.add_argument("--per-shape", metavar="JSONL",
                   help="per-shape rows (default: OUT with suffix .per_shape.jsonl); a rerun resumes from it")
    from fine2coarse.refine import DEFAULT_STEPS

    p.add_argument("--refine", type=refine_steps, nargs="?", const=DEFAULT_STEPS, default=0, metavar="STEPS",
                   help="also score f2c_refined: the cuboids refined on each shape for STEPS steps "
                        f"(fine2coarse.refine; --refine alone: {DEFAULT_STEPS})")
    p.add_argument("--keep-surplus", action="store_true",
                   help="keep the cuboids that cover < 1%% of the surface (the paper's Num; default: discard them "
                        "and report f2c_with_surplus beside f2c)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from fine2coarse.files import FolderLock

    out = Path(args.out)
    if args.limit is not None and args.limit < 1:
        raise ValueError(f"--limit {args.limit}: expected a positive number of shapes")
    rows_path = Path(args.per_shape) if args.per_shape else out.with_suffix(".per_shape.jsonl")
    # the dataset folder is never written into; a checkpoint file is never written over (a JSON may sit beside it)
    inputs = [("--data", args.data), *(("--checkpoint", c) for c in args.checkpoint if not Path(c).is_dir()),
              *(("--fixed-count", c) for c in args.fixed_count or ())]
    for option, path in (("--out", out), ("--per-shape", rows_path)):
        output_file(path, option, inputs)
    if out.resolve() == rows_path.resolve():
        raise ValueError(f"--per-shape {rows_path}: is --out too; expected two different files")
    with FolderLock(out.parent, "evaluate"), FolderLock(rows_path.parent, "evaluate"):
        return _run(args, out, rows_path)


def _run(args: argparse.Namespace, out: Path, rows_path: Path) -> int:
    from fine2coarse.evaluate import evaluate
    from fine2coarse.files import write_json
    from fine2coarse.tables import check_against_kmeans, format_table

    table, rows = evaluate(
        args.checkpoint, args.data, split=args.split, with_baselines=args.baselines,
        fixed_count=args.fixed_count, categories=args.category, limit=args.limit, seed=args.seed,
        merge_threshold=args.merge_threshold, device=args.device, rows_path=rows_path,
        progress=not args.no_progress, refine_steps=args.refine, keep_surplus=args.keep_surplus,
    )
    if not rows:
        raise ValueError(f"{args.data}: no shape could be scored")
    write_json(out, table)
    print(format_table(table))
    for line in check_against_kmeans(table):
        print(line)
    empty = sum(1 for r in rows if r["methods"].get("empty"))
    if empty:
        print(f"{empty} shape(s) had no cuboid with existence > 0.5; their most likely cuboid was scored instead")
    print(f"{len(rows)} shapes; wrote {out} and {rows_path}")
    return 0
