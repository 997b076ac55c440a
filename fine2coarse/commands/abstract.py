"""`fine2coarse abstract`: predict, merge and export the cuboid abstraction of shapes.

    fine2coarse abstract --checkpoint CKPT INPUT --out OUT [--merge-threshold T] [--format json,obj,ply,glb]
                         [--frame normalised|original] [--category CAT]

INPUT is a mesh file, a folder of meshes (searched recursively) or a prepared dataset (a folder with
manifest.csv). Per shape OUT/<name>.json holds the merged cuboids (CuboidSet JSON, see cuboids.py) in the
normalised frame of the input, normalised = (original - center) / scale, with that center and scale
under "normalization" (and "up_rotation" R_up for a dataset prepared with another up axis:
normalised = R_up (original - center) / scale); `--frame original` writes them in the input's own frame
instead (and an identity "normalization"). Meshes OUT/<name>.<fmt> show the cuboids coloured by their global index.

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

from fine2coarse.commands import finite_float

FORMATS = ("json", "obj", "ply", "glb")
MESH_SUFFIXES = (".obj", ".ply", ".off", ".stl", ".glb", ".gltf")
SURFACE_SAMPLES = 16384  # points sampled on a raw mesh before the network's seeded subset


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", metavar="INPUT", help="a mesh file, a folder of meshes or a prepared dataset")
    p.add_argument("--checkpoint", required=True, metavar="CKPT", help="a trained checkpoint")
    p.add_argument("--out", required=True, metavar="OUT", help="output folder")
    p.add_argument("--merge-threshold", type=finite_float, metavar="T",
                   help="theta_merge (default: the category's, see --category; 0 or less: no merging)")
    p.add_argument("--category", help="pick this category's theta_merge (default: the checkpoint's category)")
    p.add_argument("--format", default="json,obj", help="comma-separated subset of json,obj,ply,glb (default: json,obj)")
    p.add_argument("--frame", default="normalised", choices=("normalised", "original"),
                   help="coordinates of the written cuboids (default: normalised)")
    p.add_argument("--split", choices=("train", "test"), help="for a prepared dataset: only this split")
    p.add_argument("--seed", type=int, default=0, help="seed of the point sampling (default: 0)")
    p.add_argument("--device", default="cpu", choices=("auto", "cpu", "cuda"), help="where the network runs")
    p.add_argument("--refine", type=int, nargs="?", const=200, default=0, metavar="STEPS",
                   help="refine the kept cuboids on each shape for STEPS optimisation steps (fine2coarse.refine; "
                        "--refine alone: 200 steps; default: the network's cuboids)")
    p.add_argument("--keep-surplus", action="store_true",
                   help="keep cuboids that cover < 1%% of the surface points (default: discard them)")
    p.add_argument("--overwrite", action="store_true", help="redo shapes whose JSON already exists")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def parse_formats(text: str) -> list[str]:
    fmts = [f.strip().lower() for f in text.split(",") if f.strip()]
    bad = [f for f in fmts if f not in FORMATS]
    if bad or not fmts:
        raise ValueError(f"--format {text!r}: expected a comma-separated subset of {','.join(FORMATS)}")
    return list(dict.fromkeys(["json", *fmts]))  # the JSON is always written: it is the abstraction


# -------------------------------------------------------------------------------------------------
# Inputs: (name, load) pairs; load() -> dict with surface_points, center, scale, source (normalised frame)
def list_inputs(path: Path, split: str | None = None, category: str | None = None,
                volume_points: int = 0) -> list[tuple[str, object]]:
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such mesh file, folder or prepared dataset")
    if path.is_dir() and (path / "manifest.csv").is_file():
        from fine2coarse.data.dataset import PreparedDataset

        ds = PreparedDataset(path)
        recs = ds.records(split=split, category=category)
        if not recs:
            raise ValueError(f"{path}: prepared dataset has no usable shapes (split={split}, category={category})")
        return [(str(Path(r["file"]).with_suffix("")), ShapeInput(ds.path(r), lambda r=r: _prepared(ds, r)))
                for r in recs]
    if path.is_dir():
        files = sorted(p for p in path.rglob("*") if p.suffix.lower() in MESH_SUFFIXES and p.is_file())
        if not files:
            raise ValueError(f"{path}: no mesh files ({', '.join(MESH_SUFFIXES)}) in this folder")
        return [(str(f.relative_to(path).with_suffix("")), ShapeInput(f, lambda f=f: _mesh(f, volume_points))) for f in files]
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise ValueError(f"{path}: expected a mesh file ({', '.join(MESH_SUFFIXES)}), a folder or a prepared dataset")
    return [(path.stem, ShapeInput(path, lambda: _mesh(path, volume_points)))]


class ShapeInput:
    """One input of list_inputs: calling it loads the shape; `path` is the file it reads."""

    def __init__(self, path: Path, load):
        self.path, self._load = Path(path), load

    def __call__(self) -> dict:
        return self._load()

    def identity(self) -> dict:
        """The input file as a rerun compares it: path, size and modification time."""
        st = self.path.stat()
        return {"path": str(self.path.resolve()), "size": st.st_size, "mtime_ns": st.st_mtime_ns}


def _prepared(ds, rec) -> dict:
    import numpy as np

    d = ds.load(rec)
    return {
        "surface_points": d["surface_points"], "center": d["center"], "scale": float(d["scale"]),
        "source": str(d.get("source", rec.get("source", rec["file"]))), "category": str(d.get("category", "")),
        "up_rotation": d.get("up_rotation"), "volume_points": d.get("volume_points", np.zeros((0, 3))),
    }


def _mesh(path: Path, volume_points: int = 0) -> dict:
    """A raw mesh: read (data.io), normalise to unit bounding-box diagonal (data.normalize, +y up as
    given), sample its surface uniformly by area (data.sampling), seeded; and `volume_points` points
    inside it when asked (refinement's X_V; none when the mesh encloses no volume)."""
    import numpy as np

    from fine2coarse.data.io import load_mesh
    from fine2coarse.data.normalize import apply_normalization, normalization
    from fine2coarse.data.sampling import sample_surface

    raw = load_mesh(path, labels=False)
    if len(raw.faces) == 0:
        raise ValueError(f"{path}: no faces to sample (a point cloud?)")
    center, scale, R = normalization(raw.vertices)
    points, _, _ = sample_surface(raw.vertices, raw.faces, SURFACE_SAMPLES, np.random.default_rng(0))
    out = {"surface_points": apply_normalization(points, center, scale, R), "center": center, "scale": scale,
           "source": str(path)}
    if volume_points:
        from fine2coarse.data.sampling import sample_volume

        Vn = apply_normalization(np.asarray(raw.vertices, dtype=np.float64), center, scale, R)
        try:
            out["volume_points"] = sample_volume(Vn, np.asarray(raw.faces), volume_points, np.random.default_rng(1))
        except ValueError:  # an open surface: refinement uses L_surf alone
            out["volume_points"] = np.zeros((0, 3), np.float32)
    return out


# -------------------------------------------------------------------------------------------------
def _atomic_bytes(path: Path, data) -> None:
    from fine2coarse.files import atomic_write_bytes, atomic_write_text

    (atomic_write_text if isinstance(data, str) else atomic_write_bytes)(path, data)


def in_input_frame(cuboids, up_rotation=None):
    """The cuboids in the input's own frame. Datasets prepared with another up axis store
    normalised = R_up (original - center) / scale; then original = R_up^T normalised * scale + center,
    and each cuboid's axes turn by R_up^T as well."""
    import numpy as np
    import torch

    from fine2coarse.cuboids import CuboidSet
    from fine2coarse.geometry import matrix_to_quaternion, quaternion_to_matrix

    if up_rotation is None or np.allclose(up_rotation, np.eye(3)):
        return cuboids.in_original_frame()
    Rt = np.asarray(up_rotation, dtype=np.float64).T
    axes = quaternion_to_matrix(torch.as_tensor(cuboids.rotation)).numpy()  # (M, 3, 3)
    rot = matrix_to_quaternion(torch.as_tensor(Rt[None] @ axes)).numpy()
    return CuboidSet(rot, cuboids.translation @ Rt.T * cuboids.scale + cuboids.center, cuboids.half_size * cuboids.scale,
                     cuboids.existence.copy(), cuboids.index.copy(), list(cuboids.ancestors), cuboids.source,
                     np.zeros(3), 1.0)


def write_abstraction(cuboids, out: Path, name: str, formats: list[str], frame: str, extra: dict,
                      up_rotation=None) -> list[Path]:
    """Write OUT/name.json (+ meshes). cuboids: a CuboidSet in the normalised frame. -> written paths."""
    import numpy as np

    written = []
    cs = in_input_frame(cuboids, up_rotation) if frame == "original" else cuboids
    info = {"frame": frame, **extra}
    if up_rotation is not None and not np.allclose(up_rotation, np.eye(3)):
        info["up_rotation"] = np.asarray(up_rotation).tolist()  # normalised = R_up (original - center) / scale
    if frame == "original":
        info["input_normalization"] = {"center": cuboids.center.tolist(), "scale": cuboids.scale}
    for fmt in formats:
        path = out / f"{name}.{fmt}"
        if fmt == "json":
            cs.save_json(path, extra=info)
        else:
            if len(cs) == 0:
                continue
            _atomic_bytes(path, cs.to_trimesh().export(file_type=fmt))
        written.append(path)
    return written


def run(args: argparse.Namespace) -> int:
    from fine2coarse.checkpoints import load_model
    from fine2coarse.files import FolderLock, ensure_output_dir

    if args.refine < 0:
        raise ValueError(f"--refine {args.refine}: expected 0 or more optimisation steps")
    formats = parse_formats(args.format)
    model, cfg, meta = load_model(args.checkpoint, args.device)
    category = args.category or meta.get("category")
    theta = cfg.merge_threshold_for(category) if args.merge_threshold is None else float(args.merge_threshold)
    items = list_inputs(Path(args.input), args.split, args.category if (Path(args.input) / "manifest.csv").is_file() else None,
                        cfg.num_volume_points if args.refine else 0)
    out = ensure_output_dir(args.out)
    with FolderLock(out, "abstract"):
        return _abstract(args, items, out, model, cfg, formats, category, theta)


def _abstract(args, items, out: Path, model, cfg, formats, category, theta) -> int:
    from tqdm.auto import tqdm

    from fine2coarse.abstraction import abstract_points

    settings = run_settings(args, frame=args.frame)
    done = skipped = reused = 0
    for name, load in tqdm(items, desc="abstract", disable=args.no_progress):
        try:
            wanted = {**settings, "input": load.identity()}
        except OSError as e:
            print(f"abstract: skipped {name}: {e}")
            skipped += 1
            continue
        if not args.overwrite and _up_to_date(out, name, formats, wanted):
            done += 1
            reused += 1
            continue
        try:
            shape = load()
            cat = category or shape.get("category") or None
            th = theta if args.merge_threshold is not None or category else cfg.merge_threshold_for(cat)
            ab = abstract_points(model, cfg, shape["surface_points"], seed=args.seed, merge_threshold=th,
                                 refine_steps=args.refine, volume_points=shape.get("volume_points"),
                                 keep_surplus=args.keep_surplus, source=shape["source"], center=shape["center"],
                                 scale=shape["scale"])
            if ab.empty:
                print(f"abstract: {name}: no cuboid has existence > 0.5; writing the most likely one")
            merged = ab.merged
            extra = {"merge_threshold": th if th > 0 else None, "category": cat, "checkpoint": str(args.checkpoint),
                     "settings": wanted}
            if args.refine:
                extra["refine"] = ab.refine
            if ab.surplus is not None:
                extra["surplus_discarded"] = [int(i) for i in ab.surplus.index]
            for fmt in FORMATS:  # meshes of an earlier run that this one does not write would be stale
                if fmt not in formats:
                    (out / f"{name}.{fmt}").unlink(missing_ok=True)
            write_abstraction(merged, out, name, formats, args.frame, extra, shape.get("up_rotation"))
            done += 1
        except (ValueError, OSError, KeyError) as e:
            print(f"abstract: skipped {name}: {e}")
            skipped += 1
    print(f"abstract: {done} shapes in {out}" + (f" ({reused} up to date from an earlier run)" if reused else "")
          + (f", {skipped} skipped" if skipped else ""))
    if not done:
        raise ValueError(f"no shape could be abstracted ({skipped} skipped, reasons above); expected at least one "
                         "readable mesh or prepared shape")
    return 0


def run_settings(args, **own) -> dict:
    """Everything that decides a shape's output besides its input file, as a rerun compares it: the checkpoint by
    content (not by name), the abstraction's options and the command's `own` ones (a new option that changes
    results adds an entry). Used by `abstract` and `symmetry`."""
    from fine2coarse.files import file_hash

    return {"checkpoint_sha256": file_hash(args.checkpoint), **own, "merge_threshold": args.merge_threshold,
            "category": args.category, "seed": args.seed, "refine": args.refine,
            "keep_surplus": bool(args.keep_surplus)}


def _up_to_date(out: Path, name: str, formats: list[str], wanted: dict) -> bool:
    """Whether OUT/name.json was written with the settings `wanted` and every format in `formats` exists."""
    import json

    try:
        have = json.loads((out / f"{name}.json").read_text()).get("settings")
    except (OSError, ValueError, AttributeError):
        return False
    return have == wanted and all((out / f"{name}.{fmt}").is_file() for fmt in formats if fmt != "json")
