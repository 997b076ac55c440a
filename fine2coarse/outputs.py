"""What the batch commands write: `fine2coarse abstract` one shape's abstraction as JSON and meshes, a batch of
inputs abstracted into a folder, resumable (`abstract_inputs`); `fine2coarse symmetry` the partial symmetry groups
of each input's abstraction (`detect_input_symmetries`, same resume rule).

    >>> items = inputs.list_inputs(Path("meshes"))                                           # doctest: +SKIP
    >>> report = abstract_inputs(model, cfg, items, Path("out"), checkpoint="chair.pt")     # doctest: +SKIP

Per shape OUT/<name>.json holds the merged cuboids (CuboidSet JSON, cuboids.py) in the normalised frame of the
input, normalised = R_up (original - center) / scale, with that frame under "normalization" (R_up only when the
input was prepared with another up axis); frame="original" writes them in the input's own frame instead (and an
identity "normalization"; the input's frame under "input_normalization"). Meshes OUT/<name>.<fmt> show the
cuboids coloured by their global index; OUT/<name>.png (`write_picture`, needs the viz extra) the input mesh (or,
for a prepared shape, its surface points) beside its cuboids, and with refinement beside the network's and the
refined cuboids, in the normalised frame whatever the frame of the JSON.

Reruns: each JSON records under "settings" what made it (inputs.run_settings and the input file's size and time).
A rerun into the same OUT skips a shape only when its JSON has the same settings and every asked-for format
exists; otherwise, or with overwrite, the shape is redone (and its meshes of formats not asked for this time are
removed: they would show the old cuboids). A shape that cannot be read is skipped with a reason.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

FORMATS = ("json", "obj", "ply", "glb", "png")


def parse_formats(text: str) -> list[str]:
    """'json,obj' -> ["json", "obj"]; the JSON is always written (it is the abstraction)."""
    fmts = [f.strip().lower() for f in text.split(",") if f.strip()]
    bad = [f for f in fmts if f not in FORMATS]
    if bad or not fmts:
        raise ValueError(f"--format {text!r}: expected a comma-separated subset of {','.join(FORMATS)}")
    return list(dict.fromkeys(["json", *fmts]))


def write_abstraction(cuboids, out: Path, name: str, formats: list[str], frame: str, extra: dict) -> list[Path]:
    """Write OUT/name.json (+ meshes). cuboids: a CuboidSet in the normalised frame (it carries its frame).
    -> written paths."""
    from fine2coarse.files import atomic_write_bytes, atomic_write_text

    written = []
    cs = cuboids.in_original_frame() if frame == "original" else cuboids
    info = {"frame": frame, **extra}
    if frame == "original":
        info["input_normalization"] = cuboids.normalization()
    for fmt in formats:
        path = Path(out) / f"{name}.{fmt}"
        if fmt == "png":  # the picture needs the input shape too: write_picture
            continue
        if fmt == "json":
            cs.save_json(path, extra=info)
        else:
            if len(cs) == 0:
                continue
            data = cs.to_trimesh().export(file_type=fmt)  # text for obj, bytes for ply and glb
            (atomic_write_text if isinstance(data, str) else atomic_write_bytes)(path, data)
        written.append(path)
    return written


def picture_shape(shape: dict, mesh_file: Path | None):
    """What the picture shows as the input: the mesh of `mesh_file` in the shape's normalised frame, (V (V, 3),
    F (F, 3)), or the shape's surface points (N, 3) when there is no mesh file (a prepared shape) or it cannot be
    read again."""
    import numpy as np

    from fine2coarse.data.io import MESH_SUFFIXES, load_mesh
    from fine2coarse.data.normalize import apply_normalization

    if mesh_file is not None and Path(mesh_file).suffix.lower() in MESH_SUFFIXES:
        try:
            raw = load_mesh(mesh_file, labels=False)
        except (ValueError, OSError):
            return shape["surface_points"]
        V = apply_normalization(np.asarray(raw.vertices, dtype=np.float64), shape["center"], float(shape["scale"]),
                                shape.get("up_rotation"))
        return V, np.asarray(raw.faces)
    return shape["surface_points"]


def write_picture(ab, shape: dict, path: Path, title: str, eps_size: float, mesh_file: Path | None = None) -> Path:
    """PATH (PNG): the input (picture_shape) beside the merged cuboids of Abstraction `ab`, or, when `ab` was
    refined, beside the network's cuboids (merged at the same theta_merge) and the refined ones
    (vis.abstraction_plotter: one camera, one scale). Needs PyVista; renders off screen (Mesa's EGL)."""
    import os

    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")  # no X server needed, no X warning
    from fine2coarse.vis import save_png
    from fine2coarse.vis.abstraction import abstraction_plotter

    if ab.predicted is not None:
        from fine2coarse.merge import merge_cuboids

        theta = ab.merge_threshold
        network = merge_cuboids(ab.predicted, theta, eps_size) if theta > 0 else ab.predicted.existing()
        columns = [("network", network), ("refined", ab.merged)]
    else:
        columns = [("network", ab.merged)]
    pl = abstraction_plotter(picture_shape(shape, mesh_file), columns, title=title, off_screen=True)
    try:
        save_png(pl, path)
    finally:
        pl.close()
    return Path(path)


@dataclass
class BatchReport:
    done: int  # shapes written or up to date
    reused: int  # of them, up to date from an earlier run
    skipped: int  # shapes that could not be read or abstracted (reasons printed)


def run_batch(command: str, items, out: Path, settings: dict, files: list[str], work, *, overwrite: bool = False,
              progress: bool = True, log=print) -> BatchReport:
    """The resumable loop of a batch command: per (name, ShapeInput) the settings `wanted` (settings + the input
    file's identity); a shape whose OUT/name.json has them and whose `files` (suffixes besides json) exist is kept,
    any other is loaded and given to work(name, shape, wanted). A shape that cannot be read or worked is skipped
    with a one-line reason."""
    from tqdm.auto import tqdm

    from fine2coarse.inputs import up_to_date

    done = skipped = reused = 0
    inside = Path(out).resolve()
    for name, load in tqdm(items, desc=command, disable=not progress):
        if not (inside / name).resolve().is_relative_to(inside):  # its outputs would land outside OUT
            log(f"{command}: skipped {name}: its name leads outside {out}; expected a name inside it")
            skipped += 1
            continue
        try:
            wanted = {**settings, "input": load.identity()}
        except OSError as e:
            log(f"{command}: skipped {name}: {e}")
            skipped += 1
            continue
        if not overwrite and up_to_date(out, name, files, wanted):
            done += 1
            reused += 1
            continue
        try:
            work(name, load(), wanted)
            done += 1
        except (ValueError, OSError, KeyError) as e:
            log(f"{command}: skipped {name}: {e}")
            skipped += 1
    return BatchReport(done, reused, skipped)


def shape_abstraction(model, cfg, shape: dict, merge_threshold: float, *, seed: int = 0, refine: int = 0,
                      keep_surplus: bool = False):
    """abstraction.abstract_points of a shape as inputs.list_inputs loads it (its points, frame, X_V, subset seed)."""
    from fine2coarse.abstraction import abstract_points

    return abstract_points(model, cfg, shape["surface_points"], seed=seed, merge_threshold=merge_threshold,
                           refine_steps=refine, volume_points=shape.get("volume_points"), keep_surplus=keep_surplus,
                           source=shape["source"], center=shape["center"], scale=shape["scale"],
                           up_rotation=shape.get("up_rotation"), subset_seed=shape.get("subset_seed"))


def abstract_inputs(model, cfg, items, out: Path, *, checkpoint, formats=("json", "obj"), frame: str = "normalised",
                    category: str | None = None, merge_threshold: float | None = None, seed: int = 0,
                    refine: int = 0, keep_surplus: bool = False, overwrite: bool = False, progress: bool = True,
                    settings_category: str | None = None, log=print) -> BatchReport:
    """Abstract every (name, ShapeInput) of inputs.list_inputs into OUT (module docstring); the caller holds OUT's
    FolderLock. category picks θ_merge (None: each shape's own); merge_threshold overrides it (<= 0: none).
    settings_category: the category as the rerun settings record it (the command's --category)."""
    from fine2coarse.inputs import run_settings
    from fine2coarse.metrics import shape_seed, structure_metrics

    formats, out = list(formats), Path(out)
    settings = run_settings(checkpoint, frame=frame, merge_threshold=merge_threshold, category=settings_category,
                            seed=seed, refine=refine, keep_surplus=keep_surplus)
    theta = None if merge_threshold is None and not category else (
        cfg.merge_threshold_for(category) if merge_threshold is None else float(merge_threshold))
    files = {name: load.path for name, load in items}  # a mesh input's file: the picture draws its mesh

    def work(name: str, shape: dict, wanted: dict) -> None:
        cat = category or shape.get("category") or None
        th = theta if theta is not None else cfg.merge_threshold_for(cat)
        ab = shape_abstraction(model, cfg, shape, th, seed=seed, refine=refine, keep_surplus=keep_surplus)
        if ab.empty:
            log(f"abstract: {name}: no cuboid has existence > 0.5; writing the most likely one")
        extra = {"merge_threshold": th if th > 0 else None, "category": cat, "checkpoint": str(checkpoint),
                 "settings": wanted}
        if refine:
            extra["refine"] = ab.refine
        # how the written cuboids fit the input (normalised frame; metrics.py): F-score, stray, uncovered
        own_seed = shape.get("subset_seed")  # the seed the pipeline drew this shape's subset with, as evaluate's
        own_seed = shape_seed(seed, shape["source"]) if own_seed is None else own_seed
        extra["structure"] = structure_metrics(ab.merged, shape["surface_points"], seed=own_seed)
        if ab.surplus is not None:
            extra["surplus_discarded"] = [int(i) for i in ab.surplus.index]
        for fmt in FORMATS:  # meshes of an earlier run that this one does not write would be stale
            if fmt not in formats:
                (out / f"{name}.{fmt}").unlink(missing_ok=True)
        # the JSON is the "done" marker (inputs.up_to_date): removed first, written last, after every other file
        (out / f"{name}.json").unlink(missing_ok=True)
        write_abstraction(ab.merged, out, name, [f for f in formats if f != "json"], frame, extra)
        if "png" in formats:
            write_picture(ab, shape, out / f"{name}.png", Path(name).name, cfg.eps_size, files.get(name))
        write_abstraction(ab.merged, out, name, ["json"], frame, extra)

    return run_batch("abstract", items, out, settings, formats, work, overwrite=overwrite, progress=progress, log=log)


def detect_input_symmetries(model, cfg, items, out: Path, *, checkpoint, category: str | None = None,
                            threshold: float | None = None, merge_threshold: float | None = None, seed: int = 0,
                            refine: int = 0, keep_surplus: bool = False, pictures: bool = False,
                            overwrite: bool = False, progress: bool = True, settings_category: str | None = None,
                            log=print) -> BatchReport:
    """Per (name, ShapeInput): its merged abstraction (as abstract_inputs makes it), the partial symmetry groups
    (downstream/symmetry.detect_symmetries at theta_sym = threshold or the category's) into OUT/<name>.json, and with
    `pictures` OUT/<name>.png. A shape whose JSON has the same settings (and picture, when asked) is kept; the caller
    holds OUT's FolderLock. settings_category: the category as the rerun settings record it."""
    from fine2coarse.downstream.symmetry import detect_symmetries
    from fine2coarse.files import write_json
    from fine2coarse.inputs import run_settings

    out = Path(out)
    # what decides a shape's groups besides its input file (a rerun redoes a shape when it differs)
    settings = run_settings(checkpoint, threshold=threshold, merge_threshold=merge_threshold,
                            category=settings_category, seed=seed, refine=refine, keep_surplus=keep_surplus)

    def work(name: str, shape: dict, wanted: dict) -> None:
        cat = category or shape.get("category") or None
        th_merge = cfg.merge_threshold_for(cat) if merge_threshold is None else merge_threshold
        merged = shape_abstraction(model, cfg, shape, th_merge, seed=seed, refine=refine,
                                   keep_surplus=keep_surplus).merged
        theta = cfg.symmetry_threshold_for(cat) if threshold is None else float(threshold)
        res = detect_symmetries(shape["surface_points"], merged, theta, cfg.eps_size, cfg.symmetry_frame_scale)
        # the JSON is the "done" marker: removed first, written last, after the picture
        (out / f"{name}.json").unlink(missing_ok=True)
        (out / f"{name}.png").unlink(missing_ok=True)  # a picture of an earlier run would show other groups
        if pictures:
            from fine2coarse.downstream.pictures import symmetry_view
            from fine2coarse.vis import save_png

            pl = symmetry_view(res, off_screen=True)
            save_png(pl, out / f"{name}.png")
            pl.close()
        write_json(out / f"{name}.json", {**res.to_dict(), "category": cat, "checkpoint": str(checkpoint),
                                          "settings": wanted})
        if not progress:
            sizes = [len(g) for g in res.groups if len(g) > 1]
            log(f"symmetry: {name}: {len(merged)} cuboids, symmetric groups of sizes {sizes or 'none'}")

    return run_batch("symmetry", items, out, settings, ["png"] if pictures else [], work, overwrite=overwrite,
                     progress=progress, log=log)
