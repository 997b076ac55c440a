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
while symmetry runs.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from fine2coarse.commands import finite_float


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
    p.add_argument("--seed", type=int, default=0, help="seed of the point subsets (default: 0)")
    p.add_argument("--device", default="cpu", choices=("auto", "cpu", "cuda"), help="where the network runs")
    p.add_argument("--refine", type=int, nargs="?", const=200, default=0, metavar="STEPS",
                   help="refine the kept cuboids on each shape first (fine2coarse.refine; --refine alone: 200 steps)")
    p.add_argument("--keep-surplus", action="store_true",
                   help="keep cuboids that cover < 1%% of the surface points (default: discard them)")
    p.add_argument("--overwrite", action="store_true", help="redo shapes whose JSON already exists")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from fine2coarse.files import FolderLock, ensure_output_dir
    from fine2coarse.inference import load_model
    from fine2coarse.inputs import list_inputs

    if (args.input is None) == (args.data is None):
        raise ValueError("give either a mesh file / folder or --data DATASET (exactly one)")
    source = Path(args.data or args.input)
    model, cfg, meta = load_model(args.checkpoint, args.device)
    category = args.category or meta.get("category")
    is_dataset = source.is_dir() and (source / "manifest.csv").is_file()
    if args.data and not is_dataset:
        raise FileNotFoundError(f"{source}: --data expects a prepared dataset folder with manifest.csv")
    items = list_inputs(source, args.split, category if is_dataset else None, volume_points=bool(args.refine),
                        seed=args.seed)
    out = ensure_output_dir(args.out)
    with FolderLock(out, "symmetry"):
        return _symmetry(args, items, out, model, cfg, category)


def _symmetry(args, items, out: Path, model, cfg, category) -> int:
    from tqdm.auto import tqdm

    from fine2coarse.abstraction import abstract_points
    from fine2coarse.downstream.symmetry import detect_symmetries
    from fine2coarse.files import write_json
    from fine2coarse.inputs import run_settings, up_to_date

    # what decides a shape's groups besides its input file (a rerun redoes a shape when it differs)
    settings = run_settings(args.checkpoint, threshold=args.threshold, merge_threshold=args.merge_threshold,
                            category=args.category, seed=args.seed, refine=args.refine, keep_surplus=args.keep_surplus)
    done = skipped = 0
    for name, load in tqdm(items, desc="symmetry", disable=args.no_progress):
        path = out / f"{name}.json"
        try:
            wanted = {**settings, "input": load.identity()}
        except OSError as e:
            print(f"symmetry: skipped {name}: {e}")
            skipped += 1
            continue
        if not args.overwrite and up_to_date(out, name, ["png"] if args.pictures else [], wanted):
            done += 1
            continue
        try:
            shape = load()
            cat = category or shape.get("category") or None
            th_merge = cfg.merge_threshold_for(cat) if args.merge_threshold is None else args.merge_threshold
            merged = abstract_points(model, cfg, shape["surface_points"], seed=args.seed, merge_threshold=th_merge,
                                     refine_steps=args.refine, volume_points=shape.get("volume_points"),
                                     keep_surplus=args.keep_surplus, source=shape["source"], center=shape["center"],
                                     scale=shape["scale"], up_rotation=shape.get("up_rotation"),
                                     subset_seed=shape.get("subset_seed")).merged
            theta = cfg.symmetry_threshold_for(cat) if args.threshold is None else float(args.threshold)
            res = detect_symmetries(shape["surface_points"], merged, theta, cfg.eps_size, cfg.symmetry_frame_scale)
            (out / f"{name}.png").unlink(missing_ok=True)  # a picture of an earlier run would show other groups
            write_json(path, {**res.to_dict(), "category": cat, "checkpoint": str(args.checkpoint), "settings": wanted})
            if args.pictures:
                from fine2coarse.downstream.pictures import symmetry_view
                from fine2coarse.viz import save_png

                pl = symmetry_view(res, off_screen=True)
                save_png(pl, out / f"{name}.png")
                pl.close()
            done += 1
            sizes = [len(g) for g in res.groups if len(g) > 1]
            if args.no_progress:
                print(f"symmetry: {name}: {len(merged)} cuboids, symmetric groups of sizes {sizes or 'none'}")
        except (ValueError, OSError, KeyError) as e:
            print(f"symmetry: skipped {name}: {e}")
            skipped += 1
    print(f"symmetry: {done} shapes in {out}" + (f", {skipped} skipped" if skipped else ""))
    return 0 if done else 2
