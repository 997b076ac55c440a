"""The inputs of a batch command (`abstract`, `symmetry`) and the settings a rerun compares.

    >>> items = list_inputs(Path("meshes"))                      # doctest: +SKIP
    >>> for name, shape_input in items:                          # doctest: +SKIP
    ...     shape = shape_input()    # {"surface_points", "center", "scale", "up_rotation", "source", ...}

A loaded shape may carry "subset_seed", the seed of the network's point subset (abstraction.abstract_points).

An input is a mesh file, a folder of meshes (searched recursively) or a prepared dataset (a folder with
manifest.csv). Each shape is a (name, ShapeInput) pair; calling the ShapeInput loads the shape in the
normalised frame.

One mesh -> samples path: a raw mesh goes through exactly what `fine2coarse prepare` does to it
(data/prepare.read_and_prepare with the default PrepareSettings: read, clean, normalise, X_S of 4096 points drawn
with prepare's per-shape seed, rounded as prepare stores them), named as prepare names it (data/io.discover's key),
with the network's point subset seeded by prepare's `source` (the path relative to the input folder). So
`abstract INPUT` and `abstract` on the dataset `prepare INPUT` made give the same cuboids (tests/test_inputs.py),
for the same INPUT (a sub-folder gives other relative paths, so other subsets). X_V (refinement) is sampled only
when asked for, and a mesh that encloses no volume gets none (refinement then uses L_surf alone) where prepare would
skip it. DECISION: X_V of a raw mesh is drawn from candidates uniform in its bounding box, not from prepare's
occupancy-guided ones: the same distribution (uniform inside, the same inside test) without the 128^3 occupancy
grid, a third of a raw mesh's time to its refined cuboids (benchmarks/bench_mesh_input.py). So with refinement a raw
mesh and its prepared shape fit their cuboids to two draws of X_V; X_S, the network's input, is the same.

Measured on the 47 CC0 furniture meshes that data_samples/real was prepared from: every shape's cuboids and
normalisation are identical through both routes, with the chair and with the table checkpoint.

Reruns: `run_settings` is everything besides the input file that decides a shape's output, `ShapeInput.identity`
the input file by content, `up_to_date` says whether OUT/<name>.json was written with those settings.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from fine2coarse.data.io import MESH_SUFFIXES


class ShapeInput:
    """One input of list_inputs: calling it loads the shape; `path` is the file it reads."""

    def __init__(self, path: Path, load):
        self.path, self._load = Path(path), load

    def __call__(self) -> dict:
        return self._load()

    def identity(self) -> dict:
        """The input file as a rerun compares it: path, size and content (sha256), and the content of a mesh's part
        label sidecar (its category picks theta_merge): a file edited in place, even to the same size and time,
        is redone."""
        from fine2coarse.data.labels import sidecar_path
        from fine2coarse.files import file_hash

        st = self.path.stat()
        out = {"path": str(self.path.resolve()), "size": st.st_size, "sha256": file_hash(self.path)}
        side = sidecar_path(self.path)
        if self.path.suffix.lower() in MESH_SUFFIXES and side.is_file():
            out["sidecar_sha256"] = file_hash(side)
        return out


def list_inputs(path: Path, split: str | None = None, category: str | None = None, volume_points: bool = False,
                seed: int = 0) -> list[tuple[str, ShapeInput]]:
    """(name, ShapeInput) of every shape of a mesh file, a folder of meshes or a prepared dataset.

    split, category: for a prepared dataset, only these shapes. volume_points: also load X_V (refinement).
    seed: prepare's sampling seed for raw meshes (a prepared dataset has its samples already)."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such mesh file, folder or prepared dataset")
    if path.is_dir() and (path / "manifest.csv").is_file():
        from fine2coarse.data.dataset import PreparedDataset

        ds = PreparedDataset(path)
        recs = ds.records(split=split, category=category)
        if not recs:
            raise ValueError(f"{path}: prepared dataset has no usable shapes (split={split}, category={category})")
        return [(str(Path(r["file"]).with_suffix("")), ShapeInput(ds.path(r), lambda r=r: prepared_shape(ds, r)))
                for r in recs]
    if path.is_file() and path.suffix.lower() not in MESH_SUFFIXES:
        raise ValueError(f"{path}: expected a mesh file ({', '.join(MESH_SUFFIXES)}), a folder or a prepared dataset")
    from fine2coarse.data.io import discover

    items = [it for it in discover(path) if it.kind == "mesh"]
    if not items:
        raise ValueError(f"{path}: no mesh files ({', '.join(MESH_SUFFIXES)}) in this folder")
    return [(it.key, ShapeInput(it.path, lambda it=it: mesh_shape(it, path, volume_points, seed))) for it in items]


def prepared_shape(ds, rec) -> dict:
    """One shape of a prepared dataset as list_inputs loads it."""
    d = ds.load(rec)
    return {
        "surface_points": d["surface_points"], "center": d["center"], "scale": float(d["scale"]),
        "source": str(d.get("source", rec.get("source", rec["file"]))), "category": str(d.get("category", "")),
        "up_rotation": d.get("up_rotation"), "volume_points": d.get("volume_points", np.zeros((0, 3))),
    }


def mesh_shape(item, input: Path, volume_points: bool = False, seed: int = 0) -> dict:
    """A raw mesh through `prepare`'s path (module docstring): the arrays prepare would store for it, without the
    occupancy grid, and X_V only when `volume_points`."""
    from fine2coarse.data.prepare import PrepareSettings, read_and_prepare, source_of

    settings = PrepareSettings(seed=seed, occupancy=False)  # X_V from box candidates (module docstring)
    if not volume_points:
        settings = dataclasses.replace(settings, volume_points=0)
    from fine2coarse.metrics import shape_seed

    try:
        raw, d = read_and_prepare(item, settings, open_ok=True)
    except (ValueError, OSError):
        raise
    except Exception as e:  # noqa: BLE001 - as prepare does: any failure of one mesh is its skip reason
        from fine2coarse.data.io import ShapeError, _first_line

        raise ShapeError(f"{item.path}: failed ({type(e).__name__}: {_first_line(e)})") from None
    return {
        "surface_points": d["surface_points"], "center": d["center"], "scale": float(d["scale"]),
        "source": str(item.path), "category": raw.category or "", "up_rotation": d["up_rotation"],
        "volume_points": d["volume_points"],
        # the network's point subset is seeded by the source prepare records (the path relative to the input),
        # as for the prepared shape; the written "source" stays the path as given
        "subset_seed": shape_seed(seed, source_of(item, Path(input))),
    }


# -------------------------------------------------------------------------------------------------
def run_settings(checkpoint, *, merge_threshold, category, seed: int, refine: int, keep_surplus: bool,
                 **own) -> dict:
    """Everything that decides a shape's output besides its input file, as a rerun compares it: the checkpoint by
    content (not by name), the abstraction's options and the command's `own` ones (a new option that changes
    results adds an entry). Used by `abstract` and `symmetry`."""
    from fine2coarse import refine as refinement
    from fine2coarse.files import file_hash

    return {"checkpoint_sha256": file_hash(checkpoint), **own, "merge_threshold": merge_threshold,
            "category": category, "seed": seed, "refine": refine, "keep_surplus": bool(keep_surplus),
            **({"refine_settings": refinement.settings()} if refine else {})}


def up_to_date(out: Path, name: str, formats: list[str], wanted: dict) -> bool:
    """Whether OUT/name.json was written with the settings `wanted` and every format in `formats` exists."""
    try:
        have = json.loads((Path(out) / f"{name}.json").read_text()).get("settings")
    except (OSError, ValueError, AttributeError):
        return False
    return have == wanted and all((Path(out) / f"{name}.{fmt}").is_file() for fmt in formats if fmt != "json")
