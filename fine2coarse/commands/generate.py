"""`fine2coarse generate`: procedural part-labelled shapes as mesh files with label sidecars.

    fine2coarse generate --category chair --count 64 --seed 0 --out DIR

writes DIR/chair_0000.ply ... and, beside each mesh, chair_0000.parts.json with one part label per
face (the format is described in fine2coarse/data/labels.py). `--category all` writes one
sub-folder per category. `--variety` writes shapes of the variety corpus instead (many more sub-types:
armchairs, sofas, stools, office chairs, desks, gliders, propeller planes, running, kneeling and lying people;
the shapes `fine2coarse train --data procedural:CATEGORY` trains on, see fine2coarse/data/corpus.py).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from fine2coarse.commands import bounded_int, seed_int
from fine2coarse.data.export import FORMATS
from fine2coarse.data.generators import CATEGORIES, PART_NAMES, SUBTYPES, VARIETY_SUBTYPES


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--category", required=True, choices=CATEGORIES + ("all",), help="which collection")
    p.add_argument("--count", type=int, default=64, help="shapes per category (default: 64)")
    p.add_argument("--seed", type=seed_int, default=0, help="collection seed (default: 0)")
    p.add_argument("--start", type=bounded_int(0, 10**9), default=0, help="index of the first shape (default: 0)")
    p.add_argument("--format", default="ply", choices=FORMATS, help="mesh file format (default: ply)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--variety", action="store_true",
                   help="shapes of the variety corpus (many more sub-types; the shapes of --data procedural:CATEGORY)")


def run(args: argparse.Namespace) -> int:
    from tqdm.auto import tqdm

    from fine2coarse.data.export import write_shape
    from fine2coarse.data.generators import generate_shape, generate_variety_shape

    if args.count < 1:
        raise ValueError(f"--count {args.count}: expected at least 1")
    if args.count > 100_000:
        raise ValueError(f"--count {args.count}: expected at most 100000 shapes per category")
    if args.start < 0 or args.seed < 0:
        raise ValueError(f"--start {args.start} and --seed {args.seed}: expected values >= 0")
    cats = CATEGORIES if args.category == "all" else (args.category,)
    out = Path(args.out)
    total = 0
    make = generate_variety_shape if getattr(args, "variety", False) else generate_shape
    names = VARIETY_SUBTYPES if getattr(args, "variety", False) else SUBTYPES
    for cat in cats:
        folder = out / cat if len(cats) > 1 else out
        for i in tqdm(range(args.start, args.start + args.count), desc=cat, unit="shape", disable=args.quiet):
            write_shape(make(cat, args.seed, i), folder / f"{cat}_{i:04d}.{args.format}")
            total += 1
        print(f"{cat}: {args.count} shapes -> {folder} "
              f"(parts: {', '.join(f'{k} {n}' for k, n in enumerate(PART_NAMES[cat]))}; "
              f"sub-types: {', '.join(names[cat])})")
    return 0
