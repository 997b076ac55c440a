"""`fine2coarse symmetry`: partial symmetry groups of the cuboids by ICP with reflections.

    fine2coarse symmetry --checkpoint CKPT (--data DATASET | MESH_OR_FOLDER) --out OUT
                         [--split test] [--threshold T] [--merge-threshold T] [--pictures]

Per shape: the merged abstraction (as `fine2coarse abstract` makes it), the surface points X_S each kept
cuboid encloses (enlarged by eps_size), pairwise ICP with reflections, and the connected components of
the pairs whose Chamfer distance is below theta_sym (fine2coarse/downstream/symmetry.py: squared,
summed over both directions, read on shapes of bounding-box diagonal `symmetry_frame_scale` = 2).
X_S: the stored surface points of a prepared dataset, or those `fine2coarse prepare` would store for a mesh
(4096 points, fine2coarse/inputs.py).

Writes OUT/<name>.json = {"source": .., "cuboids": [... as `abstract` writes them ...], "normalization":
{..}, "groups": [[i, j, ...], ...], "theta_sym": .., "symmetric_pairs": [[i, j, Delta], ...]} with indices
into that "cuboids" list; every cuboid is in exactly one group (a group of one is symmetric to nothing).
A shape whose JSON records the same settings (checkpoint content hash, --threshold, --merge-threshold,
--category, --seed, the input file's size and time) and, with --pictures, whose PNG exists is skipped
(resume); otherwise, or with --overwrite, it is redone. `--pictures` adds OUT/<name>.png. OUT is locked
while symmetry runs. The per-shape work and the writing: fine2coarse/outputs.py (detect_input_symmetries).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from fine2coarse.commands import add_abstraction_options, finite_float, seed_int


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", nargs="?", metavar="MESH_OR_FOLDER", help="a mesh file or a folder of meshes")
    p.add_argument("--data", metavar="DATASET", help="a prepared dataset (instead of MESH_OR_FOLDER)")
    p.add_argument("--checkpoint", required=True, metavar="CKPT", help="a trained checkpoint")
    p.add_argument("--out", required=True, metavar="OUT", help="output folder, one JSON per shape")
    p.add_argument("--split", choices=("train", "test"), help="for a prepared dataset: only this split")
    p.add_argument("--category", help="category for theta_sym and theta_merge (default: the checkpoint's)")
    p.add_argument("--threshold", type=finite_float, metavar="T", help="theta_sym (default: the category's, config)")
    p.add_argument("--merge-threshold", type=finite_float, metavar="T",
                   help="theta_merge (default: the category's; 0 or less: no merging)")
    p.add_argument("--pictures", action="store_true", help="also render OUT/<name>.png coloured by group")
    p.add_argument("--seed", type=seed_int, default=0, help="seed of the point subsets (default: 0)")
    add_abstraction_options(p)
    p.add_argument("--overwrite", action="store_true", help="redo shapes whose JSON already exists")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from fine2coarse.checkpoints import load_model
    from fine2coarse.files import FolderLock, check_apart, ensure_output_dir, remove_stray_temporaries
    from fine2coarse.inputs import list_inputs
    from fine2coarse.outputs import detect_input_symmetries

    if (args.input is None) == (args.data is None):
        raise ValueError("give either a mesh file / folder or --data DATASET (exactly one)")
    source = Path(args.data or args.input)
    check_apart(args.out, [("--data" if args.data else "MESH_OR_FOLDER", source)])
    if args.threshold is not None and args.threshold < 0:
        raise ValueError(f"--threshold {args.threshold}: expected theta_sym >= 0")
    model, cfg, meta = load_model(args.checkpoint, args.device)
    category = args.category or meta.get("category")
    is_dataset = source.is_dir() and (source / "manifest.csv").is_file()
    if args.data and not is_dataset:
        raise FileNotFoundError(f"{source}: --data expects a prepared dataset folder with manifest.csv")
    items = list_inputs(source, args.split, category if is_dataset else None, volume_points=bool(args.refine),
                        seed=args.seed)
    out = ensure_output_dir(args.out)
    with FolderLock(out, "symmetry"):
        remove_stray_temporaries(out)  # what killed runs left half-written (only names files.temporary_path makes)
        report = detect_input_symmetries(model, cfg, items, out, checkpoint=args.checkpoint, category=category,
                                         threshold=args.threshold, merge_threshold=args.merge_threshold,
                                         seed=args.seed, refine=args.refine, keep_surplus=args.keep_surplus,
                                         pictures=args.pictures, overwrite=args.overwrite,
                                         progress=not args.no_progress, settings_category=args.category)
    print(f"symmetry: {report.done} shapes in {out}" + (f", {report.skipped} skipped" if report.skipped else ""))
    return 0 if report.done else 2
