"""Where the course notebooks find the bundled data, the shipped checkpoints and their own outputs.

The notebooks resolve every path through the package, so they run the same whatever folder the kernel
starts in, and a missing bundle is an error that says what is missing (never a silent stand-in):

    >>> from fine2coarse import course
    >>> course.shapes_dir()             # data_samples/shapes (the prepared collections)   # doctest: +SKIP
    >>> course.checkpoint("chair")      # data_samples/checkpoints/chair.pt                # doctest: +SKIP
    >>> course.checkpoint("chair", fixed_count=True)   # .../chair_fixed_count.pt           # doctest: +SKIP
    >>> course.outputs_dir("06")        # outputs/06 beside data_samples/, created          # doctest: +SKIP
"""

from __future__ import annotations

import os
from pathlib import Path

from fine2coarse.demo import default_samples


def samples_dir() -> Path:
    """The bundled data_samples/ folder (beside the package, or in the working directory).

    Raises FileNotFoundError naming the missing manifest when there is none.
    """
    return default_samples()


def shapes_dir() -> Path:
    """data_samples/shapes: the prepared shape collections (manifest.csv + one .npz per shape)."""
    return samples_dir() / "shapes"


def checkpoints_dir() -> Path:
    """data_samples/checkpoints: the shipped CPU checkpoints, their logs, summaries and snapshots."""
    path = samples_dir() / "checkpoints"
    if not path.is_dir():
        raise FileNotFoundError(f"{path}: no shipped checkpoints (`make checkpoints` trains them)")
    return path


def checkpoint(category: str, fixed_count: bool = False) -> Path:
    """The shipped fine-to-coarse checkpoint of a category, or with fixed_count its fixed-count baseline
    (schedule=constant): checkpoints.find_checkpoint in checkpoints_dir(), which goes by the files' contents
    (category and schedule) and takes the file name (`chair.pt`, `chair_fixed_count.pt`) only as a hint."""
    from fine2coarse.checkpoints import FINE_TO_COARSE, FIXED_COUNT, find_checkpoint

    return find_checkpoint(checkpoints_dir(), category, FIXED_COUNT if fixed_count else FINE_TO_COARSE)


def outputs_dir(name: str) -> Path:
    """outputs/<name> beside data_samples/ (created): where a notebook writes runs and files."""
    path = samples_dir().parent / "outputs" / name
    path.mkdir(parents=True, exist_ok=True)
    return path


def resolve(path: str | os.PathLike | None, default: Path) -> Path:
    """`path` when given (it must exist: FileNotFoundError otherwise), else `default`."""
    if path is None:
        return default
    p = Path(path).expanduser()
    if not p.exists():
        raise FileNotFoundError(f"{p}: not found (leave it None to use {default})")
    return p


def cached_run(name: str, cfg, category: str, cache_dir: str | os.PathLike, data: str | os.PathLike | None = None,
               retrain: bool = False, evaluate=None) -> dict:
    """A small training run whose result is kept in `cache_dir/<name>.json`, so a solution need not retrain.

    The cache holds the run's configuration, its log (one record per epoch) and `evaluate(model)` (a JSON-able
    dict, e.g. a summarize_abstraction on the test split). It is used only when its configuration and category
    equal the requested ones; otherwise (or with retrain=True) the run trains into outputs/<cache name>/<name>
    and the cache is rewritten atomically. Returns {"config", "category", "log", "result", "cached": bool}.
    """
    import json

    from fine2coarse.checkpoints import load_model
    from fine2coarse.train import read_log, train

    cache = Path(cache_dir) / f"{name}.json"
    wanted = {"config": cfg.to_dict(), "category": category}
    if cache.is_file() and not retrain:
        stored = json.loads(cache.read_text())
        mine = json.loads(json.dumps(wanted["config"]))
        theirs = stored.get("config", {})
        # Keys both know must agree (a key added to Config later, at its default, does not void the cache).
        same = all(theirs[k] == mine[k] for k in mine.keys() & theirs.keys())
        if same and stored.get("category") == category:
            return {**stored, "cached": True}
        print(f"{cache}: made with another configuration; training again")
    run = outputs_dir(f"{Path(cache_dir).name}_runs") / name
    train(cfg, run, data=data if data is not None else shapes_dir(), category=category, progress=False)
    model, _, _ = load_model(run / "checkpoint.pt")
    out = {**wanted, "log": read_log(run), "result": evaluate(model) if evaluate else None}
    cache.parent.mkdir(parents=True, exist_ok=True)
    from fine2coarse.files import atomic_write_text

    atomic_write_text(cache, json.dumps(out, indent=1, default=_jsonable))
    return {**json.loads(cache.read_text()), "cached": False}


def _jsonable(x):
    """numpy / torch scalars and arrays as JSON."""
    if hasattr(x, "tolist"):
        return x.tolist()
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


def output(path: str | os.PathLike | None, name: str) -> Path:
    """Where a notebook writes: `path` when given (created), else outputs/<name> (see outputs_dir)."""
    if path is None:
        return outputs_dir(name)
    p = Path(path).expanduser()
    p.mkdir(parents=True, exist_ok=True)
    return p


# -------------------------------------------------------------------------------------------------
# Finding data and checkpoints in a folder the student chose (notebooks 08 and 09)
def find_test_dataset(data: str | os.PathLike, category: str) -> Path | None:
    """The first prepared dataset under `data` (a manifest.csv, searched recursively, sorted by path) that has a
    test split of `category`; None when there is none."""
    from fine2coarse.data.dataset import PreparedDataset

    data = Path(data)
    for manifest in sorted(data.rglob("manifest.csv")) if data.is_dir() else []:
        if PreparedDataset(manifest.parent).records(split="test", category=category):
            return manifest.parent
    return None


def find_models(checkpoints: str | os.PathLike, category: str) -> tuple[Path | None, Path | None]:
    """(fine-to-coarse checkpoint, fixed-count checkpoint) of `category` under `checkpoints`, found by
    `checkpoints.find_checkpoint` (its contents decide; the fixed-count baseline is the one trained with
    schedule=constant); None where there is none."""
    from fine2coarse.checkpoints import FINE_TO_COARSE, FIXED_COUNT, find_checkpoint

    if not Path(checkpoints).is_dir():
        return None, None
    return tuple(find_checkpoint(checkpoints, category, s, missing_ok=True) for s in (FINE_TO_COARSE, FIXED_COUNT))


def shipped(category: str, checkpoints: str | os.PathLike, data: str | os.PathLike) -> tuple[Path, Path] | None:
    """(fine-to-coarse checkpoint of `category`, `data`) when `data` is a prepared dataset (has a manifest.csv) and
    `checkpoints` holds such a checkpoint; None otherwise."""
    if not Path(checkpoints).is_dir() or not (Path(data) / "manifest.csv").is_file():
        return None
    ckpt, _ = find_models(checkpoints, category)
    return (ckpt, data) if ckpt is not None else None


# -------------------------------------------------------------------------------------------------
def methods_of(shape: dict, model, category: str, fixed_model=None) -> dict:
    """{method: CuboidSet} of one prepared shape, as the evaluation table scores it: the two baselines, the
    fixed-count network (when `fixed_model` is given, merged), and the fine-to-coarse network's kept cuboids
    (f2c_unmerged) and merged abstraction (f2c), both through `abstraction.abstract_points`.

    model, fixed_model: `evaluate.LoadedCheckpoint` objects (anything with `.model` and `.cfg`)."""
    from fine2coarse.abstraction import abstract_points
    from fine2coarse.baselines import kmeans_obb, single_box
    from fine2coarse.metrics import shape_seed

    out = {"single_box": single_box(shape),
           "kmeans_obb": kmeans_obb(shape, model.cfg.kappa_min_for(category), seed=shape_seed(0, shape["source"]))}
    if fixed_model is not None:
        out["fixed_count"] = abstract_points(fixed_model.model, fixed_model.cfg, shape["surface_points"],
                                             category=category, source=shape["source"]).merged
    ab = abstract_points(model.model, model.cfg, shape["surface_points"], category=category, source=shape["source"])
    out["f2c_unmerged"] = ab.kept
    out["f2c"] = ab.merged
    return out


def reference_abstraction(category: str, index: int, num_points: int, seed: int = 0) -> dict:
    """The reference abstraction of one procedural shape: one oriented box per part piece, numbered like a
    consistent network would (`downstream.part_boxes`: the same part in the same place, the same global index).

    -> {"points" (N, 3), "labels" (N,), "part_names", "names" (one piece name per cuboid), "cuboids" (CuboidSet),
    "subtype"}; `generate_shape(category, seed, index)`, the points sampled with seed `index`."""
    from fine2coarse.data.generators import generate_shape
    from fine2coarse.downstream.part_boxes import mesh_part_cuboids, piece_names, rank_index

    sh = generate_shape(category, seed, index)
    pts, labels, pieces, cub = mesh_part_cuboids(sh.vertices, sh.faces, sh.face_labels, num_points, seed=index,
                                                 source=f"{category}_{index}")
    names = piece_names(labels, pieces, cub, sh.part_names)
    cub.index = rank_index(cub, names, sh.part_names)
    return dict(points=pts, labels=labels, part_names=list(sh.part_names), names=names, cuboids=cub,
                subtype=sh.subtype)


# -------------------------------------------------------------------------------------------------
# The network and the shape of the architecture lessons (notebooks 05 and 05b)
def lesson_network(checkpoints: str | os.PathLike, category: str):
    """-> (model, cfg, meta, trained): the shipped checkpoint of `category` under `checkpoints` when it is there;
    otherwise an untrained network of the `cpu` preset (seeded), whose token counts, tensor shapes and parameter
    counts are those of the trained one (meta then {}). Prints which of the two it is."""
    import torch

    from fine2coarse.checkpoints import load_model
    from fine2coarse.config import preset
    from fine2coarse.model import build_model

    path = Path(checkpoints) / f"{category}.pt"
    if path.is_file():
        model, cfg, meta = load_model(path)
        print(f"trained checkpoint {path}: {meta['epoch']} epochs on {meta.get('num_train_shapes', '?')} shapes")
        trained = True
    else:
        cfg, meta, trained = preset("cpu"), {}, False
        torch.manual_seed(cfg.seed)
        model = build_model(cfg).eval()
        print(f"NOTE: no checkpoint {path}. This is an UNTRAINED network (cpu preset, random weights): the shapes "
              "and counts are real, the attention patterns and cuboids are not those of a trained model.")
    print(f"architecture {cfg.architecture}: N = {cfg.num_centres} centres, K = {cfg.num_neighbours} neighbours, "
          f"D = {cfg.width}, ViT layers {cfg.encoder_layers} + {cfg.decoder_layers}, {cfg.heads} heads, "
          f"κ_max = {cfg.kappa_max} latents")
    return model, cfg, meta, trained


def lesson_shape(data: str | os.PathLike, category: str, index: int, cfg):
    """-> (item, record, X (B=1, N, 3), part labels (N,), part names, the test split's ShapeDataset) of test shape
    `index` of `category` in the prepared dataset `data`, with cfg's point count (X_S, the network's only input).
    Prints what it is."""
    from fine2coarse.data.dataset import ShapeDataset

    ds = ShapeDataset(data, split="test", category=category, num_points=cfg.num_points, num_volume_points=16,
                      train=False, seed=cfg.seed)
    item, record = ds[index], ds.records[index]
    X = item["surface_points"][None]
    part_names = record["part_names"].split("|")
    print(f"shape {record['source']} ({record['subtype']}): X_S {tuple(X.shape)}, parts {part_names}")
    return item, record, X, item["surface_labels"].numpy(), part_names, ds



# -------------------------------------------------------------------------------------------------
# Implement-it exercises: the learner's function against the package's on random inputs
def check_exercise(mine, reference, cases, name: str = "your function", atol: float = 1e-9,
                   fast: bool | None = None) -> bool | None:
    """Run `mine(*case)` and `reference(*case)` on every case (a tuple of arguments) and say what differs.

    Outputs are compared as float64 arrays (max abs difference <= atol, same shape) when numeric, else with ==
    (dicts, lists of groups). Prints one line per failing case (which case, its argument shapes, the difference)
    and a final verdict. Returns True (all agree), False (some differ), or None when `mine` is still a stub
    (raises NotImplementedError): then it prints how to go on, and with `fast` (default: F2C_FAST=1, the
    tests) it checks `reference` against itself instead, so the checker itself runs in test mode.
    """
    if fast is None:
        fast = os.environ.get("F2C_FAST", "0") == "1"
    cases = [c if isinstance(c, tuple) else (c,) for c in cases]
    try:
        mine(*cases[0])
    except NotImplementedError:
        print(f"{name}: not written yet (it raises NotImplementedError); fill it in and run this cell again.")
        if not fast:
            return None
        print("(test mode: checking the package's own function instead)")
        mine = reference
    except Exception:  # reported case by case below
        pass
    bad = 0
    for k, case in enumerate(cases):
        what = _describe(case)
        try:
            got = mine(*case)
        except Exception as e:  # the learner's code: report, go on with the other cases
            print(f"case {k} ({what}): {name} raised {type(e).__name__}: {e}")
            bad += 1
            continue
        want = reference(*case)
        problem = _difference(got, want, atol)
        if problem:
            print(f"case {k} ({what}): {problem}")
            bad += 1
    if bad:
        print(f"{name}: {bad} of {len(cases)} cases differ from the package's function")
        return False
    print(f"{name}: agrees with the package's function on all {len(cases)} random cases (atol {atol:g})")
    return True


def _describe(case: tuple) -> str:
    """Short description of a case's arguments: shapes of arrays, lengths of sequences, scalar values."""
    out = []
    for a in case:
        if hasattr(a, "shape") and getattr(a, "ndim", 0) > 0:
            out.append("x".join(str(n) for n in a.shape))
        elif hasattr(a, "__len__") and not isinstance(a, str):
            out.append(f"{type(a).__name__}[{len(a)}]")
        else:
            out.append(repr(a) if not isinstance(a, float) else f"{a:g}")
    return ", ".join(out)


def _difference(got, want, atol: float) -> str:
    """'' when `got` equals `want` (numerically within atol, or exactly), else what differs."""
    import numpy as np

    def numeric(x):
        if hasattr(x, "detach"):
            x = x.detach().cpu().numpy()
        try:
            a = np.asarray(x, dtype=np.float64)
        except (TypeError, ValueError):
            return None
        return a

    if isinstance(want, dict):
        if not isinstance(got, dict):
            return f"got a {type(got).__name__}, expected a dict"
        missing, extra = sorted(want.keys() - got.keys()), sorted(got.keys() - want.keys())
        both = sorted(want.keys() & got.keys())
        wrong = [f"{k}: {got[k]!r} (expected {want[k]!r})" for k in both if got[k] != want[k]]
        parts = ([f"missing keys {missing}"] if missing else []) + ([f"extra keys {extra}"] if extra else []) + \
            ([f"{len(wrong)} values differ, e.g. " + ", ".join(wrong[:3])] if wrong else [])
        return "; ".join(parts)
    g, w = numeric(got), numeric(want)
    if g is None or w is None:
        return "" if got == want else f"got {got!r}, expected {want!r}"
    if g.shape != w.shape:
        return f"shape {g.shape}, expected {w.shape}"
    if not np.isfinite(g).all() and not np.array_equal(np.isfinite(g), np.isfinite(w)):
        return "non-finite values where the package's are finite"
    diff = np.abs(g - w)
    worst = float(np.nanmax(diff)) if diff.size else 0.0
    if worst <= atol:
        return ""
    at = np.unravel_index(int(np.nanargmax(diff)), diff.shape) if diff.ndim else ()
    return f"max abs difference {worst:.3g} at {tuple(int(i) for i in at)}: got {g[at]:.6g}, expected {w[at]:.6g}"


def random_cuboid_set(rng, num_cuboids: int, spread: float = 0.15, half_sizes: tuple = (0.02, 0.15)):
    """A CuboidSet of `num_cuboids` randomly turned boxes (uniform random unit quaternions), centres uniform in
    [-spread, spread]^3 and half sizes uniform in `half_sizes`, γ = 1: random inputs for the exercise checkers.
    rng: a numpy Generator."""
    import numpy as np

    from fine2coarse.cuboids import CuboidSet

    q = rng.normal(size=(num_cuboids, 4))
    centres = rng.uniform(-spread, spread, (num_cuboids, 3))
    return CuboidSet.from_boxes(centres, rng.uniform(*half_sizes, (num_cuboids, 3)),
                                q / np.linalg.norm(q, axis=1, keepdims=True))


def random_labelled_shapes(rng, num_shapes: int, part_names=("seat", "back", "leg"), num_points: int = 300,
                           num_cuboids: int = 5, num_indices: int = 12) -> list:
    """Random co-segmentation training shapes (`downstream.cosegmentation.LabelledShape`): points uniform in
    [-0.3, 0.3]^3 with random part labels (about one in ten -1, unlabelled), and `random_cuboid_set` cuboids whose
    global indices are drawn from 0..num_indices-1 without repeats, so shapes share some indices and not others."""
    from fine2coarse.downstream.cosegmentation import LabelledShape

    out = []
    for k in range(num_shapes):
        cub = random_cuboid_set(rng, num_cuboids)
        cub.index = rng.choice(num_indices, num_cuboids, replace=False)
        labels = rng.integers(0, len(part_names), num_points)
        labels[rng.uniform(size=num_points) < 0.1] = -1
        out.append(LabelledShape(rng.uniform(-0.3, 0.3, (num_points, 3)), labels, list(part_names), cub,
                                 source=f"random_{k}"))
    return out
