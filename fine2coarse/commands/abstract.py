"""`fine2coarse abstract`: predict, merge and export the cuboid abstraction of shapes.

    fine2coarse abstract INPUT --out OUT [--checkpoint CKPT] [--refine [STEPS]] [--merge-threshold T]
                         [--format json,obj,ply,glb,png] [--frame normalised|original] [--category CAT]

Without --checkpoint: the shipped class-agnostic network (data_samples/checkpoints/any.pt) with refinement on, one
command for a mesh of any kind.

INPUT is a mesh file, a folder of meshes (searched recursively) or a prepared dataset (a folder with
manifest.csv); a mesh goes through what `fine2coarse prepare` does to it (fine2coarse/inputs.py), so
`abstract INPUT` and `abstract` on the dataset `prepare INPUT` made give the same cuboids (given the same INPUT:
the network's point subset is seeded by the path relative to it, as prepare records it). Per shape OUT/<name>.json
holds the merged cuboids (CuboidSet JSON, see cuboids.py) in the normalised frame of the input,
normalised = R_up (original - center) / scale, with that frame under "normalization" ("up_rotation" R_up only
for a dataset prepared with another up axis); `--frame original` writes them in the input's own frame instead
(and an identity "normalization"). Meshes OUT/<name>.<fmt> show the cuboids coloured by their global index;
`--format png` (the viz extra) pictures the input mesh (a prepared shape: its points) beside its cuboids, with
--refine beside the network's and the refined cuboids (mesh | network | refined), in the normalised frame.
The writing and the reruns: fine2coarse/outputs.py.

Reruns: each JSON records under "settings" what made it (the checkpoint's content hash, --frame,
--merge-threshold, --category, --seed and the input file's size and time). A rerun into the same OUT
skips a shape only when its JSON has the same settings and every asked-for format exists (asking for
`--format json,glb` after `json` writes the glb); otherwise, or with --overwrite, the shape is redone (and
its meshes of formats not asked for this time are removed: they would show the old cuboids).
A shape that cannot be read is skipped with a reason. OUT is locked while abstract runs.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from fine2coarse.commands import finite_float, refine_steps, seed_int
from fine2coarse.refine import DEFAULT_STEPS

ANY = "any.pt"  # the shipped class-agnostic checkpoint, the default for a mesh of any kind


def default_checkpoint() -> Path:
    """data_samples/checkpoints/any.pt beside the package, or a one-line error saying to pass --checkpoint."""
    from fine2coarse.course import checkpoints_dir

    try:
        path = checkpoints_dir() / ANY
    except FileNotFoundError:
        path = None
    if path is None or not path.is_file():
        raise FileNotFoundError(f"no --checkpoint given and the shipped {ANY} was not found beside the package; "
                                "pass --checkpoint CKPT")
    return path


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", metavar="INPUT", help="a mesh file, a folder of meshes or a prepared dataset")
    p.add_argument("--checkpoint", metavar="CKPT",
                   help="a trained checkpoint (default: the shipped class-agnostic any.pt, with --refine on)")
    p.add_argument("--out", required=True, metavar="OUT", help="output folder")
    p.add_argument("--merge-threshold", type=finite_float, metavar="T",
                   help="theta_merge (default: the category's, see --category; 0 or less: no merging)")
    p.add_argument("--category", help="pick this category's theta_merge (default: the checkpoint's category)")
    p.add_argument("--format", default="json,obj",
                   help="comma-separated subset of json,obj,ply,glb,png (default: json,obj; png: the mesh beside "
                        "its cuboids, needs fine2coarse[viz])")
    p.add_argument("--frame", default="normalised", choices=("normalised", "original"),
                   help="coordinates of the written cuboids (default: normalised)")
    p.add_argument("--split", choices=("train", "test"), help="for a prepared dataset: only this split")
    p.add_argument("--seed", type=seed_int, default=0, help="seed of the point sampling (default: 0)")
    p.add_argument("--device", default="cpu", choices=("auto", "cpu", "cuda"), help="where the network runs")
    p.add_argument("--refine", type=refine_steps, nargs="?", const=DEFAULT_STEPS, default=None, metavar="STEPS",
                   help="refine the kept cuboids on each shape for STEPS optimisation steps, with the structure "
                        f"moves (fine2coarse.refine; --refine alone: {DEFAULT_STEPS} steps; default: the network's "
                        f"cuboids, or {DEFAULT_STEPS} steps with the default checkpoint; --refine 0: none)")
    p.add_argument("--keep-surplus", action="store_true",
                   help="keep cuboids that cover < 1%% of the surface points (default: discard them)")
    p.add_argument("--overwrite", action="store_true", help="redo shapes whose JSON already exists")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from fine2coarse.checkpoints import load_model
    from fine2coarse.files import FolderLock, check_apart, ensure_output_dir, remove_stray_temporaries
    from fine2coarse.inputs import list_inputs
    from fine2coarse.outputs import abstract_inputs, parse_formats

    formats = parse_formats(args.format)
    if "png" in formats:
        import importlib.util

        if importlib.util.find_spec("pyvista") is None or importlib.util.find_spec("imageio") is None:
            raise ValueError("--format png draws with PyVista, which is not installed: "
                             "pip install 'fine2coarse[viz]'")
    if args.checkpoint is None:  # one command for any mesh: the class-agnostic network, refined
        args.checkpoint = str(default_checkpoint())
        args.refine = DEFAULT_STEPS if args.refine is None else args.refine
    args.refine = 0 if args.refine is None else args.refine
    model, cfg, meta = load_model(args.checkpoint, args.device)
    check_apart(args.out, [("INPUT", args.input)])  # OUT/<name>.obj would overwrite a mesh of INPUT
    category = args.category or meta.get("category")
    items = list_inputs(Path(args.input), args.split,
                        args.category if (Path(args.input) / "manifest.csv").is_file() else None,
                        volume_points=bool(args.refine), seed=args.seed)
    out = ensure_output_dir(args.out)
    with FolderLock(out, "abstract"):
        remove_stray_temporaries(out)  # what killed runs left half-written (only names files.temporary_path makes)
        report = abstract_inputs(model, cfg, items, out, checkpoint=args.checkpoint, formats=formats, frame=args.frame,
                                 category=category, merge_threshold=args.merge_threshold, seed=args.seed,
                                 refine=args.refine, keep_surplus=args.keep_surplus, overwrite=args.overwrite,
                                 progress=not args.no_progress, settings_category=args.category)
    print(f"abstract: {report.done} shapes in {out}"
          + (f" ({report.reused} up to date from an earlier run)" if report.reused else "")
          + (f", {report.skipped} skipped" if report.skipped else ""))
    if not report.done:
        raise ValueError(f"no shape could be abstracted ({report.skipped} skipped, reasons above); "
                         "expected at least one readable mesh or prepared shape")
    return 0
