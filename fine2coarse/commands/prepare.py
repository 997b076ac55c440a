"""`fine2coarse prepare`: meshes (a file, a folder, a ShapeNet tree) -> a training dataset folder.

    fine2coarse prepare INPUT --out DATASET [--category NAME] [--up y|z] [--workers N]

Writes one .npz per shape and DATASET/manifest.csv (see fine2coarse/data/prepare.py). Bad files are
skipped with a one-line reason; an interrupted run resumes where it stopped. A rerun redoes the shapes whose
source changed (a repaired file is retried), drops the sources that are gone and redoes everything for
another input; other settings are refused unless --overwrite (fine2coarse/data/prepare.py says exactly).
"""

from __future__ import annotations

import argparse

from fine2coarse.commands import bounded_int, seed_int

MAX_POINTS = 1 << 20  # stored samples per shape: 12 MB of float32 points


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", help="a mesh or .pts file, a folder (searched recursively) or a ShapeNet tree")
    p.add_argument("--out", required=True, help="dataset folder")
    p.add_argument("--category", default=None, help="category of every shape (default: from sidecars, "
                   "ShapeNet synsets or the first sub-folder)")
    p.add_argument("--up", default="y", choices=("y", "z"), help="up axis of the input (default: y)")
    p.add_argument("--workers", type=int, default=1, help="parallel processes (default: 1)")
    p.add_argument("--points", type=bounded_int(1, MAX_POINTS), default=4096,
                   help="surface points stored per shape (default: 4096)")
    p.add_argument("--volume-points", type=bounded_int(0, MAX_POINTS), default=4096,
                   help="volume points stored per shape (default: 4096)")
    p.add_argument("--no-occupancy", action="store_true",
                   help="do not precompute the 128^3 occupancy (store the normalised mesh instead)")
    p.add_argument("--seed", type=seed_int, default=0, help="sampling and split seed (default: 0)")
    p.add_argument("--overwrite", action="store_true",
                   help="start again even if DATASET was prepared with other settings")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from fine2coarse.data.prepare import PrepareSettings, prepare

    if args.workers < 1:
        raise ValueError(f"--workers {args.workers}: expected at least 1")
    if args.workers > 256:
        raise ValueError(f"--workers {args.workers}: expected at most 256 processes")
    settings = PrepareSettings(points=args.points, volume_points=args.volume_points, occupancy=not args.no_occupancy,
                               up=args.up, seed=args.seed, category=args.category)
    summary = prepare(args.input, args.out, settings, workers=args.workers, progress=not args.quiet,
                      overwrite=args.overwrite)
    for line in summary.lines():
        print(line)
    return 0 if summary.ok else 1
