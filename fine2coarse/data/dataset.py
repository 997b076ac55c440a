"""dataset.py
----------
Reading a prepared dataset (made by `fine2coarse prepare`, see prepare.py) for training and evaluation.

    >>> from fine2coarse.data.dataset import PreparedDataset, ShapeDataset, make_loader
    >>> ds = PreparedDataset(SAMPLES)                # data_samples/shapes: 4 categories x 40 shapes
    >>> rows = ds.records(split="test")              # manifest rows with status ok
    >>> arrays = ds.load(rows[0])                    # the npz arrays as a dict
    >>> train = ShapeDataset(SAMPLES, split="train", category="chair", num_points=1024)
    >>> loader = make_loader(train, batch_size=16, shuffle=True, seed=0)
    >>> for epoch in range(E):
    ...     train.set_epoch(epoch)                   # new point subsets every epoch
    ...     for batch in loader: ...                 # batch["surface_points"] (B, N, 3)

Item of ShapeDataset: ``surface_points`` (N, 3) float32, ``surface_normals`` (N, 3) float32,
``surface_labels`` (N,) int64, ``volume_points`` (Nv, 3) float32, ``index`` int (the position in
`records`). In training mode (train=True) the N of P stored surface points (and Nv of Q volume points)
are drawn afresh from `numpy.random.default_rng([seed, epoch, index])`; in evaluation mode
(train=False) from `default_rng([seed, index])`, the same subset on every call.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from fine2coarse import grid

# The bundled samples (made by scripts/make_data_samples.py): chair, table, airplane and human,
# 40 shapes each, 32 train / 8 test.
SAMPLES = Path(__file__).resolve().parents[2] / "data_samples" / "shapes"


class PreparedDataset:
    """A prepared dataset folder: manifest rows and per-shape arrays."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        manifest = self.root / "manifest.csv"
        if not manifest.is_file():
            hint = (" (an unfinished prepare: run it again to finish)" if (self.root / "progress.jsonl").is_file()
                    else " (make one with `fine2coarse prepare INPUT --out DATASET`)")
            raise FileNotFoundError(f"{manifest}: no manifest.csv in the dataset folder{hint}")
        try:
            with open(manifest, newline="") as f:
                self.rows = list(csv.DictReader(f))
        except (UnicodeDecodeError, csv.Error) as e:
            raise ValueError(f"{manifest}: not a readable manifest ({type(e).__name__}: {str(e)[:120]}); expected the "
                             "CSV file `fine2coarse prepare` writes") from None
        missing = {"source", "status", "reason", "category", "split", "file"} - set(self.rows[0] if self.rows else {})
        if self.rows and missing:
            raise ValueError(f"{manifest}: missing column(s) {sorted(missing)}")
        inside = self.root.resolve()
        seen: dict[str, int] = {}
        for line, r in enumerate(self.rows, start=2):
            file = r.get("file") or ""
            if file and r.get("status") == "ok":  # two rows on one file: one shape scored twice, one lost
                if file in seen:
                    raise ValueError(f"{manifest}: rows {seen[file]} and {line} both name file {file!r}; expected "
                                     "one row per shape file")
                seen[file] = line
            if r.get("status") == "ok" and not file:
                raise ValueError(f"{manifest}: row {line} ({r.get('source')!r}) has status ok but no file")
            # A manifest names shape files inside its own folder; `source` is only a name and is never opened.
            # No '..' at all: a name that leaves and re-enters the folder would name outputs outside OUT too.
            if file and (Path(file).is_absolute() or ".." in Path(file).parts
                         or not (inside / file).resolve().is_relative_to(inside)):
                raise ValueError(f"{manifest}: row {line} ({r.get('source')!r}): file {file!r} points outside the "
                                 f"dataset folder; expected a path relative to {self.root}")

    def records(self, split: str | None = None, category: str | None = None) -> list[dict]:
        """The ok rows, optionally of one split ('train' | 'test') and one category, in manifest order."""
        if split not in (None, "train", "test"):
            raise ValueError(f"split {split!r}: expected 'train', 'test' or None")
        return [
            r for r in self.rows
            if r["status"] == "ok" and (split is None or r["split"] == split)
            and (category is None or r["category"] == category)
        ]

    def categories(self) -> list[str]:
        return sorted({r["category"] for r in self.records()})

    def path(self, record: dict) -> Path:
        return self.root / record["file"]

    def load(self, record: dict) -> dict:
        """The npz arrays of a record (strings as Python str, part_names as a list)."""
        path = self.path(record)
        if not path.is_file():
            raise FileNotFoundError(f"{path}: listed in {self.root / 'manifest.csv'} but missing")
        try:
            size = npz_array_bytes(path)
            if size > MAX_SHAPE_BYTES:  # a few kB that would unpack to gigabytes
                raise ValueError(f"its arrays declare {size} bytes, expected at most {MAX_SHAPE_BYTES}")
            with np.load(path, allow_pickle=False) as z:
                out = {k: z[k] for k in z.files}
        except Exception as e:  # noqa: BLE001 - truncated or corrupt: zipfile, zlib, numpy and OS errors alike
            why = str(e).splitlines()[0] if str(e) else type(e).__name__
            raise ValueError(f"{path}: not a readable shape file ({type(e).__name__}: {why}); "
                             "prepare the dataset again to redo it") from None
        check_shape_arrays(out, path)
        for k in ("category", "source", "subtype"):
            if k in out:
                out[k] = str(out[k])
        if "part_names" in out:
            out["part_names"] = [str(n) for n in out["part_names"]]
        return out

    def __len__(self) -> int:
        return len(self.records())


MAX_SHAPE_BYTES = 1 << 30  # a prepared shape holds a few MB (4096 points and a 128^3 bit grid)


def npz_array_bytes(path) -> int:
    """The bytes the arrays of an .npz file declare in their headers, read before any array is (np.load allocates
    an array's full size from its header first)."""
    import zipfile

    total = 0
    with zipfile.ZipFile(path) as zf:
        for info in zf.infolist():
            if not info.filename.endswith(".npy"):
                continue
            with zf.open(info) as f:
                version = np.lib.format.read_magic(f)
                read = np.lib.format.read_array_header_1_0 if version == (1, 0) else \
                    np.lib.format.read_array_header_2_0
                shape, _, dtype = read(f)
                total += int(np.prod(shape, dtype=np.float64)) * dtype.itemsize
    return total


# name -> (columns, may be empty, must be finite) of the point arrays a shape file holds
_POINT_ARRAYS = {"surface_points": (3, False, True), "surface_normals": (3, True, False),
                 "volume_points": (3, True, True), "mesh_vertices": (3, True, True), "mesh_faces": (3, True, True)}


def check_shape_arrays(arrays: dict, path) -> None:
    """ValueError naming `path`, the array and what was expected, for arrays a shape file must not hold: points not
    (P, 3), empty or not finite (NaN), labels of another length, a truncated occupancy grid, a bad frame."""
    def bad(name: str, why: str) -> ValueError:
        return ValueError(f"{path}: '{name}' {why}; prepare the dataset again to redo it")

    for name, (cols, empty_ok, finite) in _POINT_ARRAYS.items():
        if name not in arrays:
            continue
        a = arrays[name]
        if a.ndim != 2 or a.shape[1] != cols or a.dtype.kind not in "fiu":
            raise bad(name, f"has shape {a.shape} ({a.dtype}), expected numbers of shape (N, {cols})")
        if not len(a) and not empty_ok:
            raise bad(name, "is empty, expected at least one point")
        if finite and a.dtype.kind == "f" and not np.isfinite(a).all():
            n = int((~np.isfinite(a)).any(1).sum())
            raise bad(name, f"holds NaN or infinite values ({n} of {len(a)} rows)")
    n = len(arrays["surface_points"]) if "surface_points" in arrays else None
    for name in ("surface_normals", "surface_labels"):
        if n is not None and name in arrays and len(arrays[name]) != n:
            raise bad(name, f"has {len(arrays[name])} rows for {n} surface points")
    if "occupancy" in arrays:
        occ, full = arrays["occupancy"], grid.RESOLUTION**3 // 8
        if occ.ndim != 1 or occ.dtype != np.uint8 or len(occ) not in (0, full):
            raise bad("occupancy", f"has shape {occ.shape} ({occ.dtype}), expected {full} packed bytes "
                                   f"(the {grid.RESOLUTION}^3 grid) or none")
    for name, shape in (("center", (3,)), ("scale", ()), ("up_rotation", (3, 3))):
        if name in arrays:
            a = arrays[name]
            if a.shape != shape or a.dtype.kind not in "fiu" or not np.isfinite(a).all():
                raise bad(name, f"is {a.shape} ({a.dtype}), expected finite numbers of shape {shape}")
    if "scale" in arrays and not float(arrays["scale"]) > 0:
        raise bad("scale", f"is {float(arrays['scale'])}, expected > 0")


def occupancy_of(arrays: dict, resolution: int = grid.RESOLUTION) -> np.ndarray:
    """The bool 128^3 occupancy ('ij' order over grid.grid_points) of loaded arrays: unpacked from
    `occupancy`, or computed from `mesh_vertices` / `mesh_faces` (datasets prepared without occupancy)."""
    if "occupancy" in arrays and len(arrays["occupancy"]):
        return grid.unpack(arrays["occupancy"], resolution)
    if "mesh_vertices" in arrays:
        from fine2coarse.data.inside import occupancy_grid

        return occupancy_grid(arrays["mesh_vertices"], arrays["mesh_faces"], resolution)
    raise ValueError(f"{arrays.get('source', 'shape')}: no occupancy and no mesh stored (a point cloud?)")


# -------------------------------------------------------------------------------------------------
try:  # torch is a core dependency; the guard keeps PreparedDataset usable in a torch-free script
    from torch.utils.data import Dataset as _TorchDataset
except ImportError:  # pragma: no cover
    _TorchDataset = object


class ShapeDataset(_TorchDataset):
    """Torch Dataset of X_S / X_V subsets of a prepared dataset (see the module docstring)."""

    def __init__(self, root, split: str | None = "train", num_points: int = 2048, num_volume_points: int = 2048,
                 train: bool = True, seed: int = 0, category: str | None = None, cache: bool = True):
        self.data = root if isinstance(root, PreparedDataset) else PreparedDataset(root)
        self.split, self.category = split, category
        self.records = self.data.records(split=split, category=category)
        if not self.records:
            raise ValueError(
                f"{self.data.root}: no ok shapes with split={split!r} category={category!r} "
                f"(categories there: {self.data.categories()})"
            )
        self.num_points, self.num_volume_points = int(num_points), int(num_volume_points)
        self.train, self.seed, self.epoch = bool(train), int(seed), 0
        self.cache = cache
        self._cache: dict[int, dict] = {}

    def set_epoch(self, epoch: int) -> None:
        """Per-epoch resampling in training mode (call before iterating over the epoch)."""
        self.epoch = int(epoch)

    def __len__(self) -> int:
        return len(self.records)

    def arrays(self, index: int) -> dict:
        if index in self._cache:
            return self._cache[index]
        a = self.data.load(self.records[index])
        keep = {k: a[k] for k in ("surface_points", "surface_normals", "surface_labels", "volume_points")}
        if self.num_volume_points and len(keep["volume_points"]) == 0:
            raise ValueError(
                f"{self.data.path(self.records[index])}: no volume points (a point cloud); "
                "use num_volume_points=0 for co-segmentation on point clouds"
            )
        if self.cache:
            self._cache[index] = keep
        return keep

    def __getitem__(self, index: int) -> dict:
        import torch

        a = self.arrays(index)
        rng = np.random.default_rng([self.seed, self.epoch, index] if self.train else [self.seed, index])
        P, Q = len(a["surface_points"]), len(a["volume_points"])
        s = rng.choice(P, self.num_points, replace=P < self.num_points)
        v = rng.choice(Q, self.num_volume_points, replace=Q < self.num_volume_points) if self.num_volume_points else []
        return {
            "surface_points": torch.from_numpy(np.ascontiguousarray(a["surface_points"][s], dtype=np.float32)),
            "surface_normals": torch.from_numpy(np.ascontiguousarray(a["surface_normals"][s], dtype=np.float32)),
            "surface_labels": torch.from_numpy(a["surface_labels"][s].astype(np.int64)),
            "volume_points": torch.from_numpy(
                np.ascontiguousarray(a["volume_points"][v], dtype=np.float32).reshape(-1, 3)),
            "index": int(index),
        }


def make_loader(dataset, batch_size: int = 16, shuffle: bool | None = None, seed: int = 0,
                num_workers: int = 0, drop_last: bool = False, batches=None):
    """A DataLoader over a ShapeDataset (or any dataset of such items): shuffled (with a seeded generator)
    in training mode by default.

    batches: the exact batches of an epoch (a list of index sequences, one per step): the loader yields
    default_collate([dataset[i] for i in batch]) for each, in order, and batch_size / shuffle / drop_last
    are not used. Training passes its seeded epoch batches this way (train._epoch_batches), so that
    num_workers > 0 computes the same items in worker processes: every item is a function of (seed, epoch,
    index), and the loader's own generator (seeded, never torch's global one) only seeds the workers.

    Worker processes get a copy of the dataset when an epoch starts (persistent_workers is off), so
    `set_epoch` before the epoch reaches them; what a worker caches (ShapeDataset's arrays) goes with it at the
    end of the epoch, so workers pay off where making an item costs more than reading it (the procedural corpus).
    """
    import torch
    from torch.utils.data import DataLoader

    g = torch.Generator()
    g.manual_seed(int(seed))
    if batches is not None:
        return DataLoader(dataset, batch_sampler=[list(map(int, b)) for b in batches], generator=g,
                          num_workers=num_workers, persistent_workers=False)
    shuffle = dataset.train if shuffle is None else shuffle
    return DataLoader(dataset, batch_size=batch_size, shuffle=shuffle, generator=g, num_workers=num_workers,
                      drop_last=drop_last, persistent_workers=False)
