"""The demo (`make demo`, `fine2coarse demo`): the main job on the bundled samples, reported in outputs/.

For every category with a checkpoint it
  1. abstracts the test shapes (predict, merge at the category's theta_merge) into OUT/abstractions/<category>/
     (JSON + OBJ, as `fine2coarse abstract` writes them);
  2. evaluates them against the baselines (`fine2coarse evaluate --baselines`: single_box, kmeans_obb,
     fixed_count) with the merge sweep, into OUT/metrics.json and OUT/table.txt;
  3. draws input shapes beside their cuboid abstractions (OUT/pictures/<category>.png);
  4. animates a training run from fine to coarse (OUT/training.gif) from the snapshots recorded while the
     checkpoint was trained (`<category>.snapshots.json` beside it);
  5. on the bundled real furniture (data_samples/real: CC0 chairs and tables, no part labels), evaluates the
     same checkpoints with and without test-time refinement (fine2coarse.refine) against k-means boxes, into
     OUT/real_metrics.json, and draws real shapes above their network and refined cuboids
     (OUT/pictures/real_<category>.png);
and writes OUT/report.md, which shows all of it. Finished steps are kept: a second run redoes nothing that
is already written (delete OUT or pass --force to redo).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

from fine2coarse.config import CATEGORIES
from fine2coarse.refine import DEFAULT_STEPS as REFINE_STEPS  # the refinement default, as `--refine` alone

ROOT = Path(__file__).resolve().parents[1]


def default_samples() -> Path:
    """data_samples/ of the source tree (or of the working directory)."""
    for base in (ROOT, Path.cwd()):
        if (base / "data_samples" / "shapes" / "manifest.csv").is_file():
            return base / "data_samples"
    raise FileNotFoundError(
        "data_samples/shapes/manifest.csv not found beside the package or in the working directory; "
        "pass --data and --checkpoints"
    )


def _log(msg: str) -> None:
    print(f"demo: {msg}", flush=True)


# -------------------------------------------------------------------------------------------------
def shape_mesh(record: dict, arrays: dict):
    """The input mesh of a bundled procedural shape in the normalised frame, regenerated from its seed and
    index (the bundle stores points only), or None when the record is not a procedural shape."""
    try:
        from fine2coarse.data.generators import generate_shape

        seed, index = int(record["seed"]), int(record["index"])
        shape = generate_shape(record["category"], seed, index)
    except (KeyError, ValueError, TypeError):
        return None
    from fine2coarse.data.normalize import apply_normalization

    R = arrays.get("up_rotation")
    verts = apply_normalization(np.asarray(shape.vertices), arrays["center"], float(arrays["scale"]), R)
    # Sanity check: the regenerated mesh must cover the stored surface points.
    pts = arrays["surface_points"]
    if np.abs(verts.min(0) - pts.min(0)).max() > 0.02 or np.abs(verts.max(0) - pts.max(0)).max() > 0.02:
        return None
    return verts, np.asarray(shape.faces), np.asarray(shape.face_labels)


def side_by_side_png(items: list[tuple[str, dict, object, object]], path: Path, tile=(300, 300)) -> Path:
    """One column per shape: the input (mesh coloured by part, else its points) above its cuboids.

    items: (title, arrays, mesh or None, cuboids), cuboids a CuboidSet or a list of (label, CuboidSet), one row
    each (e.g. the network's cuboids, then the refined ones)."""
    import pyvista as pv

    from fine2coarse.vis import cuboid_plotter, y_up

    cols = len(items)
    rows = 1 + max(1 if not isinstance(it[3], list) else len(it[3]) for it in items)
    pl = pv.Plotter(shape=(rows, cols), off_screen=True, window_size=[tile[0] * cols, tile[1] * rows], border=False)
    for c, (title, arrays, mesh, cuboids) in enumerate(items):
        pl.subplot(0, c)
        if mesh is not None:
            v, f, lab = mesh
            poly = pv.PolyData(v.astype(np.float64), np.hstack([np.full((len(f), 1), 3), f]).ravel())
            poly.cell_data["part"] = lab
            pl.add_mesh(poly, scalars="part", cmap="tab10", clim=[0, 9], show_scalar_bar=False)
        elif "surface_labels" in arrays:
            cloud = pv.PolyData(arrays["surface_points"].astype(np.float64))
            cloud.point_data["part"] = arrays["surface_labels"]
            pl.add_mesh(cloud, scalars="part", cmap="tab10", clim=[0, 9], show_scalar_bar=False, point_size=3)
        else:  # a real shape without part labels
            pl.add_mesh(pv.PolyData(arrays["surface_points"].astype(np.float64)), color="tan", point_size=3)
        pl.add_text(title, font_size=8)
        y_up(pl)
        for r, (label, cs) in enumerate(cuboids if isinstance(cuboids, list) else [("", cuboids)], start=1):
            pl.subplot(r, c)
            cuboid_plotter(cs, plotter=pl, title=f"{label}{len(cs)} cuboids")
            y_up(pl)
    path.parent.mkdir(parents=True, exist_ok=True)
    pl.screenshot(str(path))
    pl.close()
    return path


# -------------------------------------------------------------------------------------------------
def run_demo(
    out: str | Path = "outputs",
    data: str | Path | None = None,
    checkpoints: str | Path | None = None,
    categories: list[str] | None = None,
    pictures: int = 4,
    limit: int | None = None,
    force: bool = False,
    progress: bool = True,
) -> dict:
    """Run the demo; returns {"table": ..., "report": path, "seconds": ...}. See the module docstring."""
    from fine2coarse.checkpoints import FIXED_COUNT, find_checkpoint
    from fine2coarse.cuboids import CuboidSet
    from fine2coarse.data.dataset import PreparedDataset
    from fine2coarse.tables import check_against_kmeans, format_table

    # Off-screen pictures without an X server (Mesa's EGL), unless the caller chose otherwise.
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    os.environ.setdefault("PYVISTA_OFF_SCREEN", "true")
    t0 = time.perf_counter()
    out = Path(out)
    samples = None if (data and checkpoints) else default_samples()
    data = Path(data) if data else samples / "shapes"
    checkpoints = Path(checkpoints) if checkpoints else samples / "checkpoints"
    if not (data / "manifest.csv").is_file():
        raise FileNotFoundError(f"{data}: not a prepared dataset (no manifest.csv)")
    if not checkpoints.is_dir():
        raise FileNotFoundError(f"{checkpoints}: no checkpoint folder")
    ds = PreparedDataset(data)
    ckpts = _checkpoints_of(checkpoints, categories, ds)
    cats = list(ckpts)
    if not cats:
        raise FileNotFoundError(f"{checkpoints}: no <category>.pt checkpoint for a category with test shapes in {data}")
    _log(f"categories {cats}; data {data}; checkpoints {checkpoints}; writing {out}/")

    # 1. abstractions of the test shapes
    for cat in cats:
        _abstract_test_shapes(data, ckpts[cat], out / "abstractions" / cat, cat, force, progress)

    # 2. the paper's table with baselines and the merge sweep
    _log("the table against the baselines (single_box, kmeans_obb, fixed_count) with the merge sweep")
    fixed = [p for p in (find_checkpoint(checkpoints, c, FIXED_COUNT, recursive=False, missing_ok=True)
                         for c in cats) if p]
    table = _scored(out / "metrics.json", ckpts, fixed, data, limit, progress, force)
    text = format_table(table)
    verdicts = check_against_kmeans(table)
    (out / "table.txt").write_text(text + "\n\n" + "\n".join(verdicts) + "\n")
    print(text)
    print("\n".join(verdicts))

    # 3. pictures: input beside abstraction
    def bundled_items(cat):
        items = []
        for rec in ds.records("test", cat)[:pictures]:
            name = str(Path(rec["file"]).with_suffix(""))
            arrays = ds.load(rec)
            cs = CuboidSet.load_json(out / "abstractions" / cat / f"{name}.json")
            items.append((f"{Path(name).name} ({rec.get('subtype', '')})", arrays, shape_mesh(rec, arrays), cs))
        return items

    pics = _pictures(out, {cat: f"{cat}.png" for cat in cats}, force, bundled_items)

    # 4. the training animation, from the snapshots recorded while the checkpoint was trained
    gif = gif_cat = None
    for cat in cats:
        snap_path = checkpoints / f"{cat}.snapshots.json"
        if not snap_path.is_file():
            continue
        gif, gif_cat = out / "training.gif", cat
        if force or not gif.is_file():
            from fine2coarse.snapshots import load_snapshots, render_gif

            source, _ = load_snapshots(snap_path)
            rec = next((r for r in ds.records(category=cat) if r["source"] == source), None)
            points = ds.load(rec)["surface_points"][:2048] if rec else None
            render_gif(snap_path, gif, points)
            _log(f"wrote {gif} from {snap_path}")
        break

    # 5. real furniture: the same checkpoints, with and without test-time refinement
    real = _real_shapes(out, samples, checkpoints, categories, force, limit, progress, pictures)

    # 6. the report
    report = out / "report.md"
    lines = [
        "# fine2coarse demo report",
        "",
        f"Bundled collections `{data}`, checkpoints `{checkpoints}`; test split of each category.",
        "Command: `make demo` (= `fine2coarse demo --out outputs`).",
        "",
        "## Structured shape reconstruction (the paper's table)",
        "",
        "Num = mean number of cuboids, CD = Chamfer distance (unsquared, mean of both directions, shapes of unit",
        "bounding-box diagonal), IoU on the 128³ grid. `f2c` is merged at the category's θ_merge, `f2c_unmerged`",
        "keeps every cuboid with γ > 0.5 that covers at least 1 % of the surface points; `f2c_with_surplus` keeps",
        "the others too (the paper's Num); `fixed_count` is the same network trained with Γ = κ_min from epoch 0.",
        "",
        "```",
        text,
        "```",
        "",
        *[f"- {v}" for v in verdicts],
        "",
        "## Shapes and their abstractions",
        "",
        "Top: the input shape coloured by part; bottom: its cuboids, coloured by global cuboid index (the same",
        "index has the same colour in every shape).",
        "",
    ]
    for cat, path in pics.items():
        lines += [f"### {cat}", "", f"![{cat}]({path.relative_to(out).as_posix()})", ""]
    if real is not None:
        lines += ["## Real furniture", "",
                  f"The same checkpoints on the bundled real chairs and tables (`{real['data']}`, "
                  "CC0 furniture kits, test",
                  "split), as the network predicts them (`f2c`) and refined on each shape with the training losses",
                  "(`f2c_refined`, `--refine 200`, fine2coarse/refine.py), against k-means boxes at the same count.",
                  "", "```", real["text"], "```", ""]
        for cat, path in real["pictures"].items():
            lines += [f"### real {cat}: shape, network cuboids, refined cuboids", "",
                      f"![real {cat}]({path.relative_to(out).as_posix()})", ""]
    if gif is not None:
        lines += ["## A training run from fine to coarse", "",
                  f"The {gif_cat} checkpoint's training run: the cuboids of one test shape every few epochs.", "",
                  f"![training]({gif.relative_to(out).as_posix()})", ""]
    seconds = time.perf_counter() - t0
    lines += [f"Written in {seconds:.0f} s."]
    report.write_text("\n".join(lines) + "\n")
    _log(f"wrote {report} ({seconds:.0f} s)")
    return {"table": table, "report": report, "seconds": seconds, "real": None if real is None else real["table"]}


def _abstract_test_shapes(data: Path, checkpoint: Path, out: Path, category: str, force: bool, progress: bool) -> None:
    """Step 1 for one category: what `fine2coarse abstract DATA --checkpoint CKPT --out OUT --split test
    --category CAT --format json,obj` writes (the same library calls, the same rerun settings)."""
    from fine2coarse.checkpoints import load_model
    from fine2coarse.files import FolderLock, ensure_output_dir
    from fine2coarse.inputs import list_inputs
    from fine2coarse.outputs import abstract_inputs

    model, cfg, _ = load_model(checkpoint, "cpu")
    items = list_inputs(data, "test", category)
    out = ensure_output_dir(out)
    with FolderLock(out, "abstract"):
        report = abstract_inputs(model, cfg, items, out, checkpoint=checkpoint, formats=["json", "obj"],
                                 category=category, overwrite=force, progress=progress, settings_category=category)
    print(f"abstract: {report.done} shapes in {out}"
          + (f" ({report.reused} up to date from an earlier run)" if report.reused else "")
          + (f", {report.skipped} skipped" if report.skipped else ""))
    if not report.done:
        raise RuntimeError(f"demo: abstract failed for {category}")


def _scored(metrics: Path, checkpoints: dict, fixed: list, data: Path, limit, progress: bool, force: bool,
            refine_steps: int = 0) -> dict:
    """The evaluation table of `data`'s test split (with the baselines), from `metrics` when it is there and not
    `force`; otherwise computed (per-shape rows beside it, so an interrupted demo resumes) and written."""
    from fine2coarse.evaluate import evaluate
    from fine2coarse.files import write_json

    if force or not metrics.is_file():
        table, _ = evaluate(list(checkpoints.values()), data, split="test", with_baselines=True, fixed_count=fixed,
                            categories=list(checkpoints), limit=limit, progress=progress, refine_steps=refine_steps,
                            rows_path=metrics.with_name(metrics.stem + "_rows.jsonl"))
        write_json(metrics, table)
    return json.loads(metrics.read_text())


def _checkpoints_of(checkpoints: Path, categories, ds) -> dict:
    """{category: its fine-to-coarse checkpoint in the folder `checkpoints`} for the categories with test shapes
    in `ds` (checkpoints.find_checkpoint: the file's contents decide, the shipped name breaks ties)."""
    from fine2coarse.checkpoints import find_checkpoint

    found = {c: find_checkpoint(checkpoints, c, recursive=False, missing_ok=True) for c in categories or CATEGORIES}
    return {c: p for c, p in found.items() if p is not None and ds.records("test", c)}


def _pictures(out: Path, files: dict, force: bool, items_of) -> dict:
    """{category: OUT/pictures/<file>}: each drawn by side_by_side_png(items_of(category)) unless it is there
    (and not `force`)."""
    pics = {}
    for cat, name in files.items():
        path = pics[cat] = out / "pictures" / name
        if path.is_file() and not force:
            continue
        side_by_side_png(items_of(cat), path)
        _log(f"wrote {path}")
    return pics


def _real_shapes(out: Path, samples: Path | None, checkpoints: Path, categories, force: bool, limit, progress: bool,
                 pictures: int) -> dict | None:
    """Step 5: the bundled real furniture (samples/real) through the checkpoints, raw and refined; None when
    the demo runs on other data or nothing is bundled."""
    from fine2coarse.abstraction import abstract_points
    from fine2coarse.checkpoints import load_model
    from fine2coarse.data.dataset import PreparedDataset
    from fine2coarse.tables import format_table

    data = None if samples is None else samples / "real"
    if data is None or not (data / "manifest.csv").is_file():
        return None
    ds = PreparedDataset(data)
    ckpts = _checkpoints_of(checkpoints, categories, ds)
    if not ckpts:
        return None
    cats = list(ckpts)
    _log(f"real furniture {cats}: the table with and without refinement ({REFINE_STEPS} steps)")
    table = _scored(out / "real_metrics.json", ckpts, [], data, limit, progress, force, REFINE_STEPS)
    def real_items(cat):
        model, cfg, _ = load_model(ckpts[cat])
        items = []
        for rec in ds.records("test", cat)[:pictures]:
            arrays = ds.load(rec)
            kw = dict(category=cat, source=str(arrays.get("source", rec["source"])), center=arrays["center"],
                      scale=float(arrays["scale"]), volume_points=arrays.get("volume_points"))
            raw = abstract_points(model, cfg, arrays["surface_points"], **kw).merged
            refined = abstract_points(model, cfg, arrays["surface_points"], refine_steps=REFINE_STEPS, **kw).merged
            items.append((Path(rec["source"]).stem, arrays, None, [("network: ", raw), ("refined: ", refined)]))
        return items

    pics = _pictures(out, {cat: f"real_{cat}.png" for cat in cats}, force, real_items)
    return {"data": data, "table": table, "text": format_table(table), "pictures": pics}
