"""corpus.py
---------
The procedural variety corpus as a torch Dataset, generated on the fly: a pre-training run can see tens
of thousands of distinct part-labelled shapes without storing any.

    >>> from fine2coarse.data.corpus import ProceduralCorpus
    >>> ds = ProceduralCorpus("chair", seed=0, length=20000, num_surface_points=2048, num_volume_points=2048)
    >>> item = ds[17]            # shape 17 of the chair corpus with seed 0: built, sampled, returned
    >>> item["surface_points"].shape, item["volume_points"].shape
    (torch.Size([2048, 3]), torch.Size([2048, 3]))

Shape i is `generators.generate_variety_shape(category, seed, i)` (deterministic from (seed, i)); its
X_S and X_V are drawn by `prepare.prepare_arrays`, the same code `fine2coarse prepare` runs, so a
corpus item is what a prepared dataset of the same shape would give (normalised to a unit bounding-box
diagonal, surface points uniform by area with normals and part labels, volume points uniform inside by
the winding number). Items have the keys of `dataset.ShapeDataset`: ``surface_points`` (N, 3) float32,
``surface_normals`` (N, 3) float32, ``surface_labels`` (N,) int64, ``volume_points`` (Nv, 3) float32,
``index`` int.

Randomness, all from seeds, so items are identical in the main process and in DataLoader workers:
- the shape: `(seed, shape index)`;
- its samples: `default_rng([seed, shape index, epoch, SAMPLING_STREAM])` in training mode (fresh
  points every epoch after `set_epoch`), `[seed, shape index, 0, SAMPLING_STREAM]` in evaluation mode;
- ``fresh_shapes=True``: epoch e reads shapes ``e * length .. e * length + length - 1``, so every epoch
  sees new shapes (otherwise the same `length` shapes every epoch, with new points);
- ``cache=True``: each shape is built and sampled once, with pool_factor times the points, and every
  epoch draws new subsets from the pool (as `ShapeDataset` does from a prepared file); the cost of an
  epoch after the first is then that of a prepared dataset (the cache lives in the process that reads
  the item: with DataLoader workers, use persistent workers, or `fill_cache(workers)` first, which
  builds the shapes in parallel processes; `open_procedural` does so when cfg.num_workers > 1);
- ``split="test"``: shape indices start at TEST_OFFSET, disjoint from any training index.
``category=None`` interleaves the four categories (item i is category ``CATEGORIES[i % 4]``); ``category="any"``
interleaves those and the random part assemblies (``CORPUS_CATEGORIES[i % 5]``): the class-agnostic networks' corpus.

DECISION: no 128^3 occupancy for training items (the loss needs only X_S and X_V), and X_V proposed in the bounding
box with the first batch of candidates sized from the shape's exact volume (`prepare_arrays(fit_volume_batch=True)`):
the inside test is nearly all of an item's cost; a cached pool costs once (evidence: docs/results.md#the-corpus).

Training on it: `fine2coarse train --data procedural:chair` (`open_procedural`, called from
`train.open_dataset`).
"""

from __future__ import annotations

import numpy as np

from fine2coarse.data.generators import CATEGORIES, CORPUS_CATEGORIES, VARIETY_SUBTYPES, generate_variety_shape
from fine2coarse.data.io import RawShape, ShapeError
from fine2coarse.data.prepare import PrepareSettings, prepare_arrays

try:  # torch is a core dependency; the guard keeps the corpus usable in a torch-free script
    from torch.utils.data import Dataset as _TorchDataset
except ImportError:  # pragma: no cover
    _TorchDataset = object

SAMPLING_STREAM = 0x5A3F
TEST_OFFSET = 1_000_000_000  # test shapes: indices TEST_OFFSET, TEST_OFFSET + 1, ...
PREFIX = "procedural"
DEFAULT_LENGTH = 4096
ANY = "any"  # every corpus category mixed: the four and the assemblies (a checkpoint trained on it covers every one)


class ProceduralCorpus(_TorchDataset):
    """Torch Dataset of procedural variety shapes, built and sampled on the fly (module docstring)."""

    def __init__(self, category: str | None = "chair", seed: int = 0, length: int = DEFAULT_LENGTH,
                 num_surface_points: int = 2048, num_volume_points: int = 2048, train: bool = True,
                 split: str = "train", fresh_shapes: bool = False, cache: bool = False, pool_factor: int = 2):
        if category is not None and category not in CORPUS_CATEGORIES + (ANY,):
            raise ValueError(f"procedural corpus: unknown category {category!r}; "
                             f"expected one of {list(CORPUS_CATEGORIES + (ANY,))} or None (the four)")
        if split not in ("train", "test"):
            raise ValueError(f"procedural corpus: split {split!r}: expected 'train' or 'test'")
        if int(length) < 1:
            raise ValueError(f"procedural corpus: length {length}: expected at least 1 shape")
        if int(num_surface_points) < 1 or int(num_volume_points) < 0:
            raise ValueError(f"procedural corpus: num_surface_points ({num_surface_points}) must be >= 1 and "
                             f"num_volume_points ({num_volume_points}) >= 0")
        self.category, self.seed, self.length = category, int(seed), int(length)
        self.num_points, self.num_volume_points = int(num_surface_points), int(num_volume_points)
        self.train, self.split, self.fresh_shapes = bool(train), split, bool(fresh_shapes)
        self.epoch = 0
        if cache and fresh_shapes:
            raise ValueError("procedural corpus: cache and fresh_shapes exclude each other "
                             "(fresh shapes are never reused)")
        self.cache, self.pool_factor = bool(cache), int(pool_factor)
        if self.pool_factor < 1:
            raise ValueError(f"procedural corpus: pool_factor {pool_factor}: expected >= 1")
        k = self.pool_factor if self.cache else 1
        self.settings = PrepareSettings(points=self.num_points * k, volume_points=self.num_volume_points * k,
                                        occupancy=False, precision_bits=0).check()
        self._cache: dict[int, dict] = {}

    def __len__(self) -> int:
        return self.length

    def set_epoch(self, epoch: int) -> None:
        """New point samples (and, with fresh_shapes, new shapes) for the epoch; call before iterating."""
        self.epoch = int(epoch)

    @property
    def categories(self) -> tuple[str, ...]:
        if self.category in (None, ANY):
            return CATEGORIES if self.category is None else CORPUS_CATEGORIES
        return (self.category,)

    def shape_key(self, index: int) -> tuple[str, int]:
        """(category, shape index) of item `index` in the current epoch."""
        if not 0 <= index < self.length:
            raise IndexError(f"procedural corpus: index {index} out of range [0, {self.length})")
        cats = self.categories
        category, k = cats[index % len(cats)], index // len(cats)
        per_cat = -(-self.length // len(cats))  # items per category per epoch (rounded up)
        if self.fresh_shapes:
            k += self.epoch * per_cat
        if self.split == "test":
            k += TEST_OFFSET
        return category, k

    def shape(self, index: int):
        """The LabelledMesh of item `index` (in metres, before normalisation)."""
        category, k = self.shape_key(index)
        return generate_variety_shape(category, self.seed, k)

    def arrays(self, index: int) -> dict:
        """The prepare_arrays dict of item `index` (X_S, normals, labels, X_V in the normalised frame)."""
        if index in self._cache:
            return self._cache[index]
        category, k = self.shape_key(index)
        s = generate_variety_shape(category, self.seed, k)
        raw = RawShape(s.vertices, s.faces, s.face_labels, s.part_names, category, s.subtype)
        epoch = self.epoch if self.train and not self.cache else 0
        rng = np.random.default_rng([self.seed, k, epoch, SAMPLING_STREAM])
        name = f"{PREFIX}:{category} seed {self.seed} shape {k} ({s.subtype})"
        try:
            out = prepare_arrays(raw, self.settings, rng, name=name, fit_volume_batch=True)
        except ShapeError as e:  # a generator bug: name the shape so it can be reproduced
            raise ShapeError(f"{e} (generate_variety_shape({category!r}, {self.seed}, {k}))") from None
        out["subtype"] = s.subtype
        out["category"] = category
        if self.cache:
            self._cache[index] = {key: out[key] for key in ("surface_points", "surface_normals", "surface_labels",
                                                            "volume_points", "subtype", "category")}
        return out

    def __getitem__(self, index: int) -> dict:
        import torch

        index = int(index)
        a = self.arrays(index)
        s = v = slice(None)
        if self.cache:  # subsets of the cached pool, new ones every epoch in training mode (as ShapeDataset)
            _, k = self.shape_key(index)
            rng = np.random.default_rng([self.seed, k, self.epoch if self.train else 0, SAMPLING_STREAM, 1])
            s = rng.choice(len(a["surface_points"]), self.num_points, replace=False)
            v = (rng.choice(len(a["volume_points"]), self.num_volume_points, replace=False)
                 if self.num_volume_points else s[:0])
        return {
            "surface_points": torch.from_numpy(np.ascontiguousarray(a["surface_points"][s], dtype=np.float32)),
            "surface_normals": torch.from_numpy(np.ascontiguousarray(a["surface_normals"][s], dtype=np.float32)),
            "surface_labels": torch.from_numpy(np.asarray(a["surface_labels"][s]).astype(np.int64)),
            "volume_points": torch.from_numpy(
                np.ascontiguousarray(a["volume_points"][v], dtype=np.float32).reshape(-1, 3)),
            "index": index,
        }

    def fill_cache(self, workers: int = 0, progress: bool = False) -> int:
        """Build and sample every shape of a cached corpus now, in `workers` processes (0: here).
        -> the number of shapes computed. The items are the same as computed one by one (each from
        its own seeds); with workers, an epoch's worth of shapes costs 1 / workers of the time."""
        if not self.cache:
            raise ValueError("procedural corpus: fill_cache needs cache=True (a fixed set of shapes)")
        todo = [i for i in range(self.length) if i not in self._cache]
        from tqdm.auto import tqdm

        bar = tqdm(total=len(todo), desc="procedural corpus", unit="shape", disable=not progress)
        if workers <= 1 or len(todo) <= 1:
            for i in todo:
                self.arrays(i)
                bar.update(1)
        else:
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor

            ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
            with ProcessPoolExecutor(workers, mp_context=ctx) as pool:
                chunk = max(1, len(todo) // (8 * workers))
                for i, arrays in zip(todo, pool.map(_cached_arrays, [(self, i) for i in todo], chunksize=chunk)):
                    self._cache[i] = arrays
                    bar.update(1)
        bar.close()
        return len(todo)

    def __getstate__(self):  # worker processes get the settings, not the cache
        state = dict(self.__dict__)
        state["_cache"] = {}
        return state

    def describe(self) -> str:
        cats = ", ".join(f"{c} ({len(VARIETY_SUBTYPES[c])} sub-types)" for c in self.categories)
        fresh = ", new shapes every epoch" if self.fresh_shapes else ""
        return f"procedural corpus: {self.length} {self.split} shapes of {cats}, seed {self.seed}{fresh}"


def _cached_arrays(job) -> dict:
    corpus, index = job
    corpus.arrays(index)
    return corpus._cache[index]


def is_procedural(data) -> bool:
    """True for a `--data` value that names the procedural corpus ('procedural:chair', ...)."""
    return isinstance(data, str) and (data == PREFIX or data.startswith(PREFIX + ":"))


def parse_spec(spec: str) -> dict:
    """'procedural:CATEGORY[:LENGTH[:SEED[:MODE]]]' -> ProceduralCorpus keyword arguments.

    CATEGORY is one of the four, 'assembly', 'all' (the four) or 'any' (the four and the assemblies); MODE is
    'fresh' (new shapes every epoch) or 'cached' (the same LENGTH shapes every epoch, built and sampled once, new
    point subsets every epoch).

    >>> parse_spec("procedural:chair:20000")
    {'category': 'chair', 'length': 20000}
    """
    form = "'procedural:CATEGORY[:LENGTH[:SEED[:MODE]]]'"
    if not is_procedural(spec):
        raise ValueError(f"{spec!r}: a procedural corpus is named {form}")
    fields = spec.split(":")[1:]
    if len(fields) > 4:
        raise ValueError(f"{spec!r}: expected {form} (at most four fields)")
    out: dict = {}
    if fields and fields[0] not in ("", "all"):
        if fields[0] not in CORPUS_CATEGORIES + (ANY,):
            raise ValueError(f"{spec!r}: unknown category {fields[0]!r}; expected one of "
                             f"{list(CORPUS_CATEGORIES + (ANY,))} or 'all'")
        out["category"] = fields[0]
    else:
        out["category"] = None
    for key, text in zip(("length", "seed"), fields[1:3]):
        try:
            out[key] = int(text)
        except ValueError:
            raise ValueError(f"{spec!r}: {key} {text!r} is not an integer") from None
        if out[key] < (1 if key == "length" else 0):
            raise ValueError(f"{spec!r}: {key} {out[key]}: expected {'>= 1' if key == 'length' else '>= 0'}")
    if len(fields) == 4:
        if fields[3] not in ("fresh", "cached"):
            raise ValueError(f"{spec!r}: mode {fields[3]!r}: expected 'fresh' or 'cached'")
        out["fresh_shapes"] = fields[3] == "fresh"
        out["cache"] = fields[3] == "cached"
    return out


def open_procedural(spec: str, cfg, category: str | None = None, split: str = "train",
                    train: bool = True) -> ProceduralCorpus:
    """The ProceduralCorpus that `--data procedural:...` names, with the config's point counts.

    A category in the spec wins over `category` (train's --category); given both ways they must agree.
    The seed is the spec's or cfg.seed. DECISION: without a MODE, training reads new shapes every
    epoch ('fresh': E epochs see E x LENGTH distinct shapes) and the test split is a fixed set.
    """
    kw = parse_spec(spec)
    if kw["category"] is not None and category is not None and kw["category"] != category:
        raise ValueError(f"--data {spec!r} names category {kw['category']!r} but --category is {category!r}")
    cat = kw["category"] if kw["category"] is not None else category
    fresh = kw.get("fresh_shapes", True) and split == "train"
    ds = ProceduralCorpus(cat, seed=kw.get("seed", cfg.seed), length=kw.get("length", DEFAULT_LENGTH),
                          num_surface_points=cfg.num_points, num_volume_points=cfg.num_volume_points,
                          train=train, split=split, fresh_shapes=fresh, cache=kw.get("cache", False))
    if ds.cache and cfg.num_workers > 1:  # build the cached shapes in parallel before training starts
        ds.fill_cache(cfg.num_workers)
    return ds
