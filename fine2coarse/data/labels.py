"""labels.py
---------
The per-face part-label sidecar that `fine2coarse generate` writes beside each mesh, and that
`fine2coarse prepare` reads back.

For a mesh ``NAME.ply`` the sidecar is ``NAME.parts.json``::

    {
      "format": "fine2coarse-parts/1",
      "category": "chair",
      "subtype": "four_legs",            # "" when unknown
      "part_names": ["back", "seat", "leg", "arm"],
      "face_labels": [1, 1, 1, 0, ...],  # one int per face of the mesh file, in file order;
                                         # an index into part_names, -1 = unknown
      "seed": 0, "index": 3,             # optional: how a procedural shape was made
      "params": {...}                    # optional: the generator's parameters
    }

The face order is the order of the faces in the mesh file. Any tool that keeps face order (trimesh
with ``process=False``, Blender with "keep vertex order", MeshLab without cleaning) keeps the labels valid.
"""

from __future__ import annotations

import json
import reprlib
from pathlib import Path

import numpy as np

FORMAT = "fine2coarse-parts/1"
SUFFIX = ".parts.json"


def sidecar_path(mesh_path: str | Path) -> Path:
    """NAME.ext -> NAME.parts.json (in the same folder)."""
    p = Path(mesh_path)
    return p.with_name(p.stem + SUFFIX)


def write_sidecar(path: str | Path, face_labels, part_names, category="", subtype="", **extra) -> None:
    """Write a sidecar atomically."""
    path = Path(path)
    data = {
        "format": FORMAT,
        "category": str(category),
        "subtype": str(subtype),
        "part_names": [str(n) for n in part_names],
        "face_labels": [int(x) for x in np.asarray(face_labels).ravel()],
        **extra,
    }
    from fine2coarse.files import atomic_write_json

    atomic_write_json(path, data, separators=(",", ":"), default=_json_default)


MAX_SIDECAR_BYTES = 256 << 20  # a label per face: tens of millions of faces


def read_sidecar(path: str | Path, num_faces: int | None = None) -> dict:
    """Read and check a sidecar: returns the dict with `face_labels` as an int16 array.

    Raises ValueError naming the file and the key when the content is not what is expected.
    """
    path = Path(path)
    size = path.stat().st_size
    if size > MAX_SIDECAR_BYTES:
        raise ValueError(f"{path}: {size} bytes, expected a part-label file of at most {MAX_SIDECAR_BYTES} bytes")
    try:
        data = json.loads(path.read_text(errors="replace"))
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: not a JSON part-label file ({e})") from None
    except RecursionError:
        raise ValueError(f"{path}: not a part-label file (nested too deep)") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        got = data.get("format") if isinstance(data, dict) else data
        raise ValueError(f"{path}: key 'format' must be {FORMAT!r}, got {reprlib.repr(got)}")
    for key in ("part_names", "face_labels"):
        if not isinstance(data.get(key), list):
            raise ValueError(f"{path}: key {key!r} must be a list")
    if not all(isinstance(n, str) for n in data["part_names"]):
        raise ValueError(f"{path}: 'part_names' must be a list of strings")
    for key in ("category", "subtype"):
        if not isinstance(data.get(key, ""), str):
            raise ValueError(f"{path}: key {key!r} must be a string")
    try:
        labels = np.asarray(data["face_labels"], dtype=np.int64).reshape(-1)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{path}: 'face_labels' must be a list of whole numbers") from None
    if len(labels) != len(data["face_labels"]):
        raise ValueError(f"{path}: 'face_labels' must be a flat list of whole numbers")
    L = len(data["part_names"])
    if len(labels) and (labels.min() < -1 or labels.max() >= L):
        raise ValueError(f"{path}: 'face_labels' must lie in [-1, {L - 1}] (there are {L} part names)")
    if num_faces is not None and len(labels) != num_faces:
        raise ValueError(f"{path}: {len(labels)} face labels for a mesh with {num_faces} faces")
    data["face_labels"] = labels.astype(np.int16)
    data.setdefault("category", "")
    data.setdefault("subtype", "")
    return data


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"cannot write {type(o).__name__} to JSON")
