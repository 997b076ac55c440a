"""`fine2coarse demo`: abstract, evaluate and report on the bundled samples (see fine2coarse.demo)."""

from __future__ import annotations

import argparse

from fine2coarse.commands import bounded_int


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", default="outputs", help="output folder (default: outputs)")
    p.add_argument("--data", help="prepared dataset (default: data_samples/shapes)")
    p.add_argument("--checkpoints", help="folder of <category>.pt checkpoints (default: data_samples/checkpoints)")
    p.add_argument("--categories", nargs="*", help="only these categories")
    p.add_argument("--pictures", type=bounded_int(0, 64), default=4,
                   help="shapes per category in the pictures (default: 4)")
    p.add_argument("--limit", type=bounded_int(1, 1_000_000),
                   help="evaluate at most this many test shapes per category")
    p.add_argument("--force", action="store_true", help="redo steps whose outputs exist")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")


def run(args: argparse.Namespace) -> int:
    from fine2coarse.demo import run_demo
    from fine2coarse.files import FolderLock, ensure_output_dir

    with FolderLock(ensure_output_dir(args.out), "demo"):
        run_demo(args.out, args.data, args.checkpoints, args.categories, args.pictures, args.limit, args.force,
                 not args.no_progress)
    return 0
