"""prepare.py
----------
Turn meshes (a file, a folder, a ShapeNet tree) into a training dataset: `fine2coarse prepare`.

For every shape: read, check, clean, normalise (normalize.py), then sample X_S (surface points,
normals, part labels) and X_V (volume points), and compute the 128^3 ground-truth occupancy of the
evaluation grid with the winding number (inside.py). One compressed ``.npz`` per shape::

    surface_points  float32 (P, 3)   X_S, normalised frame
    surface_normals float32 (P, 3)
    surface_labels  int16   (P,)     part id, -1 unknown
    part_names      str     (L,)
    volume_points   float32 (Q, 3)   X_V, uniform inside ((0, 3) for point clouds)
    occupancy       uint8            grid.pack(bool 128^3 over grid.grid_points())   [with occupancy]
    mesh_vertices   float32 (V, 3), mesh_faces int32 (F, 3): the normalised mesh     [without occupancy]
    center float64 (3,), scale float64 (), up_rotation float64 (3, 3):
                    normalised = up_rotation (original - center) / scale
    category, source, subtype  str

and ``DATASET/manifest.csv`` with the columns of `MANIFEST_COLUMNS` (status ok | skipped; skipped rows
carry a one-line reason; split train | test, a fixed-seed 4:1 split per category).

DECISION: the occupancy is precomputed (about a second per shape, a few kB per shape bit-packed and
compressed) so evaluation needs no mesh; ``--no-occupancy`` stores the normalised mesh instead and
`dataset.occupancy_of` computes the grid when it is needed.

Resuming and reruns: each finished shape is written to a temporary name and renamed (atomic), and only
then appended to ``DATASET/progress.jsonl`` with the size and modification time of its source file (and
of its label sidecar or .seg file). A rerun (interrupted or not) into the same DATASET:

- reuses a shape whose journal row has the same source stamp and whose .npz exists (a skipped shape
  with the same stamp stays skipped, with its reason);
- redoes a shape whose source (or sidecar) changed since, so a repaired file that was skipped is retried,
  and any shape missing from the journal (interrupted before its row was written);
- drops the rows (and removes the .npz) of sources that are no longer in the input;
- redoes every shape when the input is another folder or file than the one recorded in prepare.json;
- refuses other settings (points, seed, up axis, ...) unless --overwrite, which starts again.

The manifest is rewritten at the end from the journal; a torn last journal line (a killed run) is
dropped. DATASET is locked while prepare runs: a second process stops with "DATASET is in use by process PID".
"""

from __future__ import annotations

import csv
import dataclasses
import io as _io
import json
import os
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fine2coarse import grid
from fine2coarse.data import io as shape_io
from fine2coarse.data.inside import candidate_cells, occupancy_grid
from fine2coarse.data.normalize import apply_normalization, clean_mesh, normalization
from fine2coarse.data.sampling import (
    estimate_normals,
    expected_batch,
    face_areas_normals,
    sample_surface,
    sample_volume,
)
from fine2coarse.files import (
    FolderLock,
    atomic_path,
    atomic_write_json,
    atomic_write_text,
    check_apart,
    ensure_output_dir,
    read_jsonl,
    remove_stray_temporaries,
    write_jsonl,
)

MANIFEST_COLUMNS = (
    "source", "status", "reason", "category", "split", "file", "subtype", "kind",
    "num_faces", "part_names", "seed", "index",
)
FORMAT_VERSION = 1


@dataclass(frozen=True)
class PrepareSettings:
    points: int = 4096  # P, |X_S| stored per shape (training draws its num_points from these)
    volume_points: int = 4096  # Q, |X_V| stored per shape
    occupancy: bool = True  # precompute the 128^3 occupancy (else store the normalised mesh)
    up: str = "y"
    seed: int = 0  # sampling seeds and the train/test split
    category: str | None = None  # forces the category of every shape
    test_fraction: float = 0.2  # the paper's 4:1 split
    # DECISION: point coordinates are rounded to multiples of 2^-precision_bits (2^-14 = 6e-5 of the unit
    # diagonal, 1/128 of a grid cell) before they are stored: the compressed npz shrinks by a third,
    # which keeps data_samples/ small. 0 stores full float32.
    precision_bits: int = 14

    def check(self) -> "PrepareSettings":
        if self.points < 1 or self.volume_points < 0:
            raise ValueError(f"points ({self.points}) must be >= 1 and volume_points ({self.volume_points}) >= 0")
        if self.up not in ("y", "z"):
            raise ValueError(f"up axis {self.up!r}: expected 'y' or 'z'")
        if not 0 <= self.precision_bits <= 23:
            raise ValueError(f"precision_bits {self.precision_bits}: expected 0 (full float32) .. 23")
        if not 0.0 <= self.test_fraction < 1.0:
            raise ValueError(f"test_fraction {self.test_fraction}: expected a value in [0, 1)")
        return self


@dataclass
class Summary:
    ok: int
    skipped: int
    reused: int  # finished in an earlier run
    rows: list
    out: Path

    def lines(self) -> list[str]:
        out = [f"{self.ok} shapes prepared ({self.reused} from an earlier run), {self.skipped} skipped -> {self.out}"]
        out += [f"  skipped {r['source']}: {r['reason']}" for r in self.rows if r["status"] == "skipped"]
        return out


# -------------------------------------------------------------------------------------------------
def shape_rng(seed: int, key: str) -> np.random.Generator:
    """The sampling generator of one shape: independent of the order and the worker that prepares it."""
    return np.random.default_rng([int(seed), zlib.crc32(key.encode())])


def prepare_arrays(raw: shape_io.RawShape, settings: PrepareSettings, rng: np.random.Generator, name: str = "",
                   kind: str = "mesh", fit_volume_batch: bool = False, open_ok: bool = False) -> dict:
    """The npz arrays of one shape (see the module docstring). Raises ShapeError with the skip reason.

    fit_volume_batch: size the first batch of X_V candidates from the shape's volume
    (sampling.expected_batch) instead of the default; for shapes known to be closed (the procedural
    corpus, corpus.py), where it saves most of the inside tests. Off for `prepare`, whose files stay
    as they were.
    open_ok: a surface that encloses no volume gets an empty X_V (0, 3) instead of the skip reason (for
    `abstract`, where X_V only serves refinement, which then uses L_surf alone). X_V is drawn after X_S from
    the same generator, so X_S is the same either way."""
    err = shape_io.ShapeError
    V = np.asarray(raw.vertices, dtype=np.float64)
    F = np.asarray(raw.faces, dtype=np.int64)
    is_points = kind == "points"
    if len(V) == 0:
        raise err(f"{name}: empty (no vertices)")
    if not np.isfinite(V).all():
        bad = int((~np.isfinite(V)).any(1).sum())
        raise err(f"{name}: NaN/inf vertex coordinates ({bad} of {len(V)} vertices)")
    if len(F) == 0 and not is_points:
        raise err(f"{name}: no faces ({len(V)} vertices and no triangles)")
    center, scale, R = normalization(V, settings.up) if np.ptp(V, 0).any() else (None, 0.0, None)
    if not scale:
        raise err(f"{name}: zero area (all {len(V)} vertices coincide)")
    out = dict(center=center, scale=np.float64(scale), up_rotation=R)
    if is_points:
        P = apply_normalization(V, center, scale, R)
        labels = raw.labels if raw.labels is not None else np.full(len(P), -1, np.int16)
        pick = rng.choice(len(P), settings.points, replace=len(P) < settings.points)
        normals = estimate_normals(P)
        out.update(surface_points=_round(P[pick], settings), surface_normals=normals[pick],
                   surface_labels=np.asarray(labels, np.int16)[pick], volume_points=np.zeros((0, 3), np.float32))
        if settings.occupancy:
            out["occupancy"] = np.zeros(0, np.uint8)  # unknown for point clouds (see manifest kind)
        return out
    V, F, labels = clean_mesh(V, F, raw.labels)
    if len(F) == 0 or face_areas_normals(V, F)[0].sum() <= 0:
        raise err(f"{name}: zero area (every face is degenerate)")
    Vn = apply_normalization(V, center, scale, R)
    P, N, L = sample_surface(Vn, F, settings.points, rng, labels)
    occ = occupancy_grid(Vn, F) if settings.occupancy else None
    cells = candidate_cells(occ, Vn, F) if occ is not None else None
    try:
        first = expected_batch(Vn, F, settings.volume_points) if fit_volume_batch and cells is None else None
        X_V = (sample_volume(Vn, F, settings.volume_points, rng, cells, first_batch=first) if settings.volume_points
               else np.zeros((0, 3), np.float32))
    except ValueError as e:
        if not open_ok:
            raise err(f"{name}: {e}") from None
        X_V = np.zeros((0, 3), np.float32)
    out.update(surface_points=_round(P, settings), surface_normals=N, surface_labels=L,
               volume_points=_round(X_V, settings))
    if occ is not None:
        out["occupancy"] = grid.pack(occ)
    else:
        out["mesh_vertices"] = Vn.astype(np.float32)
        out["mesh_faces"] = F.astype(np.int32)
    out["_num_faces"] = len(F)
    return out


def _round(x: np.ndarray, settings: PrepareSettings) -> np.ndarray:
    if not settings.precision_bits:
        return np.asarray(x, np.float32)
    q = float(2**settings.precision_bits)
    return (np.round(np.asarray(x, np.float64) * q) / q).astype(np.float32)


def _category(item: shape_io.Item, raw: shape_io.RawShape, settings: PrepareSettings) -> str:
    if settings.category:
        return settings.category
    if raw.category:
        return raw.category
    if item.category:
        return item.category
    info = shape_io.shapenet_info(item.path)
    if info:
        return info[0]
    parts = item.key.split("/")
    return parts[0] if len(parts) > 1 else "unknown"


def source_of(item: shape_io.Item, input: Path) -> str:
    """The shape's `source` (manifest column): its path relative to the input folder (or to the folder of an
    input file), else the path as given."""
    base = input if input.is_dir() else input.parent
    return item.path.relative_to(base).as_posix() if item.path.is_relative_to(base) else str(item.path)


def read_and_prepare(item: shape_io.Item, settings: PrepareSettings, open_ok: bool = False):
    """Read one item and make its arrays: the one mesh -> samples path (`prepare` and `abstract` on a mesh).
    -> (RawShape, arrays of prepare_arrays, seeded by shape_rng(settings.seed, item.key)). Raises ShapeError,
    ValueError or OSError with the reason."""
    if item.kind == "points":
        raw = shape_io.load_points(item.path, item.seg)
    else:
        raw = shape_io.load_mesh(item.path)
    arrays = prepare_arrays(raw, settings, shape_rng(settings.seed, item.key), str(item.path), item.kind,
                            open_ok=open_ok)
    return raw, arrays


def process_item(item: shape_io.Item, out_dir: Path, settings: PrepareSettings, source: str, file: str) -> dict:
    """Prepare one item and write its npz atomically. -> its manifest row (status ok or skipped)."""
    row = dict.fromkeys(MANIFEST_COLUMNS, "")
    row.update(source=source, kind=item.kind, file=file)
    try:
        raw, arrays = read_and_prepare(item, settings)
        category = _category(item, raw, settings)
    except (ValueError, FileNotFoundError, OSError) as e:
        reason = str(e).splitlines()[0] if str(e) else type(e).__name__
        prefix = f"{item.path}: "
        row.update(status="skipped", reason=reason[len(prefix):] if reason.startswith(prefix) else reason, file="",
                   stamp=source_stamp(item))
        return row
    except Exception as e:  # noqa: BLE001 - a batch job reports any failure of one shape and goes on
        row.update(status="skipped", reason=f"failed ({type(e).__name__}: {shape_io._first_line(e)})", file="",
                   stamp=source_stamp(item))
        return row
    num_faces = arrays.pop("_num_faces", 0)
    arrays.update(
        part_names=np.array(list(raw.part_names), dtype=str),
        category=np.array(category),
        source=np.array(source),
        subtype=np.array(raw.subtype or ""),
    )
    target = out_dir / file
    target.parent.mkdir(parents=True, exist_ok=True)
    save_npz(target, arrays)
    row["stamp"] = source_stamp(item)
    extra = {}
    side = shape_io.sidecar_path(item.path)
    if item.kind == "mesh" and side.is_file():
        try:
            meta = json.loads(side.read_text())
            extra = {k: meta.get(k, "") for k in ("seed", "index")}
        except (OSError, json.JSONDecodeError):
            pass
    row.update(status="ok", category=category, subtype=raw.subtype or "", num_faces=num_faces,
               part_names="|".join(raw.part_names), **extra)
    return row


def save_npz(path: Path, arrays: dict) -> None:
    """np.savez_compressed, but byte-for-byte reproducible (fixed zip timestamps) and atomic
    (written to a temporary name, files.temporary_path, then renamed)."""
    import zipfile

    with atomic_path(path) as tmp:
        with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            for key, value in arrays.items():
                info = zipfile.ZipInfo(f"{key}.npy", date_time=(1980, 1, 1, 0, 0, 0))
                info.compress_type = zipfile.ZIP_DEFLATED
                buf = _io.BytesIO()
                np.lib.format.write_array(buf, np.asanyarray(value), allow_pickle=False)
                zf.writestr(info, buf.getvalue())


def _work(args) -> dict:
    return process_item(*args)


# -------------------------------------------------------------------------------------------------
def source_stamp(item: shape_io.Item) -> list:
    """[size, mtime_ns] of the item's file, its label sidecar and its .seg file (None for a missing one):
    a rerun redoes a shape whose stamp changed."""
    def one(p) -> list | None:
        try:
            st = Path(p).stat()
        except (OSError, TypeError):
            return None
        return [st.st_size, st.st_mtime_ns]

    return [one(item.path), one(shape_io.sidecar_path(item.path)), one(item.seg) if item.seg else None]


def _read_journal(path: Path) -> dict[str, dict]:
    """The journal's rows by source (the last row of a source wins); a torn last line is skipped."""
    return {row["source"]: row for row in read_jsonl(path) if isinstance(row, dict) and "source" in row}


def seeded_order(rows: list[dict], seed: int, *salt: int) -> dict[str, list[dict]]:
    """Per category, its ok rows in a fixed-seed order: sorted by source, then permuted with the generator seeded
    by (seed, crc32(category), *salt). The draw behind the train/test split and the folds of data/folds.py."""
    by_cat: dict[str, list[dict]] = {}
    for r in rows:
        if r["status"] == "ok":
            by_cat.setdefault(r["category"], []).append(r)
    out = {}
    for cat, group in sorted(by_cat.items()):
        group.sort(key=lambda r: r["source"])
        perm = np.random.default_rng([int(seed), zlib.crc32(cat.encode()), *map(int, salt)]).permutation(len(group))
        out[cat] = [group[k] for k in perm]
    return out


def assign_splits(rows: list[dict], seed: int, test_fraction: float = 0.2) -> None:
    """The fixed-seed split (in place): per category, the first round(n * test_fraction) ok rows of
    `seeded_order` become 'test', the rest 'train' (4:1 for 0.2)."""
    for r in rows:
        r["split"] = ""
    for group in seeded_order(rows, seed).values():
        n_test = int(round(len(group) * test_fraction))
        for rank, r in enumerate(group):
            r["split"] = "test" if rank < n_test else "train"


def write_manifest(path: Path, rows: list[dict]) -> None:
    buf = _io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(MANIFEST_COLUMNS), extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in sorted(rows, key=lambda r: r["source"]):
        w.writerow(r)
    atomic_write_text(path, buf.getvalue())


def prepare(input, out, settings: PrepareSettings | None = None, workers: int = 1, progress: bool = True,
            overwrite: bool = False) -> Summary:
    """Prepare every shape under `input` into the dataset folder `out` (resumable; see the module
    docstring for what a rerun does). -> Summary."""
    settings = (settings or PrepareSettings()).check()
    input, out = Path(input), Path(out)
    items = shape_io.discover(input)
    check_apart(out, [("INPUT", input)])  # DATASET never over, in or around its meshes
    ensure_output_dir(out)
    with FolderLock(out, "prepare"):
        remove_stray_temporaries(out)
        return _prepare(input, out, items, settings, workers, progress, overwrite)


def _prepare(input: Path, out: Path, items, settings: PrepareSettings, workers: int, progress: bool,
             overwrite: bool) -> Summary:
    settings_path, journal_path = out / "prepare.json", out / "progress.jsonl"
    wanted = {"format_version": FORMAT_VERSION, **dataclasses.asdict(settings)}
    previous_input = None
    if settings_path.is_file() and not overwrite:
        try:
            have = json.loads(settings_path.read_text())
        except (OSError, ValueError):
            have = {}
        if not isinstance(have, dict):
            have = {}
        previous_input = have.pop("input", None)
        if have != wanted:
            diff = {k: (have.get(k), v) for k, v in wanted.items() if have.get(k) != v}
            raise ValueError(
                f"{out}: was prepared with other settings {diff} (earlier, now); "
                "use another --out, or --overwrite to start again"
            )
    if overwrite and journal_path.exists():
        journal_path.unlink()
    here = str(input.resolve())
    done = _read_journal(journal_path)
    if previous_input is not None and previous_input != here and done:
        print(f"prepare: {out} was prepared from {previous_input}, now from {here}: every shape is redone")
        done = {}
    atomic_write_json(settings_path, {**wanted, "input": here}, indent=2)

    jobs, rows, reused = [], [], 0
    seen: set[str] = set()
    for it in items:
        source = source_of(it, input)
        file = it.key + ".npz"
        seen.add(source)
        prev = done.get(source)
        if prev is not None and prev.get("stamp") == source_stamp(it) and (
                prev["status"] == "skipped" or (prev.get("file") == file and (out / file).is_file())):
            rows.append(prev)
            reused += 1
            continue
        jobs.append((it, out, settings, source, file))
    # sources that are gone: their rows are dropped and their files removed (inside DATASET only)
    inside = out.resolve()
    for source, prev in done.items():
        if source not in seen and prev.get("file"):
            stale = (out / prev["file"]).resolve()
            if stale.is_relative_to(inside) and stale.suffix == ".npz" and stale.is_file():
                stale.unlink()
    # the journal again without torn lines and rows of other inputs, before appending to it
    write_jsonl(journal_path, [done[s] for s in sorted(done) if s in seen])

    from tqdm.auto import tqdm

    bar = tqdm(total=len(items), initial=reused, desc="prepare", unit="shape", disable=not progress)
    with open(journal_path, "a") as journal:

        def record(row: dict) -> None:
            journal.write(json.dumps(row) + "\n")
            journal.flush()
            os.fsync(journal.fileno())
            rows.append(row)
            bar.update(1)
            if row["status"] == "skipped":
                bar.write(f"skipped {row['source']}: {row['reason']}")

        if workers <= 1 or len(jobs) <= 1:
            for job in jobs:
                record(process_item(*job))
        else:
            import multiprocessing as mp

            with mp.get_context("spawn").Pool(workers) as pool:
                for row in pool.imap_unordered(_work, jobs, chunksize=1):
                    record(row)
    bar.close()
    rows = [r for r in rows if r["source"] in seen]
    assign_splits(rows, settings.seed, settings.test_fraction)
    write_manifest(out / "manifest.csv", rows)
    ok = sum(r["status"] == "ok" for r in rows)
    return Summary(ok=ok, skipped=len(rows) - ok, reused=reused, rows=rows, out=out)
