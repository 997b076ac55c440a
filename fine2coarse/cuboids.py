"""`CuboidSet`: one shape's cuboid abstraction, as the library passes it around and writes it.

A CuboidSet holds M cuboids of one shape in numpy (see geometry.py for the convention):

    rotation (M, 4) unit quaternions (w, x, y, z)   translation (M, 3)   half_size (M, 3)
    existence (M,) gamma in [0, 1]
    index (M,) the global cuboid index: the latent l_c^m the cuboid came from, consistent across a collection
    ancestors (M,) Python ints: bit m set <=> predicted cuboid m was merged into this one (the paper's
               binary ancestor encoding); an unmerged cuboid m has ancestors == 1 << m

JSON (written by `fine2coarse abstract`)::

    {"source": "...", "cuboids": [{"rotation": [w, x, y, z], "translation": [x, y, z],
      "half_size": [x, y, z], "existence": g, "index": i, "ancestors": a}, ...],
     "normalization": {"center": [x, y, z], "scale": s}}

Cuboids are in the normalised frame of the input: normalised = (original - center) / scale.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class CuboidSet:
    rotation: np.ndarray
    translation: np.ndarray
    half_size: np.ndarray
    existence: np.ndarray
    index: np.ndarray
    ancestors: list = field(default_factory=list)
    source: str = ""
    center: np.ndarray = field(default_factory=lambda: np.zeros(3))
    scale: float = 1.0

    def __post_init__(self) -> None:
        self.rotation = np.asarray(self.rotation, dtype=np.float64).reshape(-1, 4)
        M = len(self.rotation)
        self.translation = np.asarray(self.translation, dtype=np.float64).reshape(M, 3)
        self.half_size = np.asarray(self.half_size, dtype=np.float64).reshape(M, 3)
        self.existence = np.asarray(self.existence, dtype=np.float64).reshape(M)
        self.index = np.asarray(self.index, dtype=np.int64).reshape(M)
        if not self.ancestors:
            self.ancestors = [1 << int(i) for i in self.index]
        self.ancestors = [int(a) for a in self.ancestors]
        if len(self.ancestors) != M:
            raise ValueError(f"CuboidSet: {len(self.ancestors)} ancestors for {M} cuboids")
        self.center = np.asarray(self.center, dtype=np.float64).reshape(3)
        self.scale = float(self.scale)

    def __len__(self) -> int:
        return len(self.rotation)

    # ---------------------------------------------------------------------------------------------
    def subset(self, keep) -> "CuboidSet":
        """The cuboids selected by a boolean mask or an index array."""
        keep = np.asarray(keep)
        if keep.dtype == bool:
            keep = np.flatnonzero(keep)
        return CuboidSet(
            self.rotation[keep], self.translation[keep], self.half_size[keep], self.existence[keep],
            self.index[keep], [self.ancestors[i] for i in keep], self.source, self.center, self.scale,
        )

    def existing(self, threshold: float = 0.5) -> "CuboidSet":
        """The cuboids with gamma > threshold (the paper keeps gamma > 0.5)."""
        return self.subset(self.existence > threshold)

    def in_original_frame(self) -> "CuboidSet":
        """The same cuboids in the input mesh's own frame: original = normalised * scale + center."""
        return CuboidSet(
            self.rotation.copy(), self.translation * self.scale + self.center, self.half_size * self.scale,
            self.existence.copy(), self.index.copy(), list(self.ancestors), self.source, np.zeros(3), 1.0,
        )

    def tensors(self, dtype=None):
        """(rotation (1, M, 4), translation (1, M, 3), half_size (1, M, 3)) as torch tensors."""
        import torch

        dtype = dtype or torch.float64
        return tuple(torch.as_tensor(a, dtype=dtype)[None] for a in (self.rotation, self.translation, self.half_size))

    def to_trimesh(self):
        from fine2coarse.geometry import to_trimesh

        return to_trimesh(self.rotation, self.translation, self.half_size, self.index)

    def to_pyvista(self):
        from fine2coarse.geometry import to_pyvista

        return to_pyvista(self.rotation, self.translation, self.half_size, self.index)

    # ---------------------------------------------------------------------------------------------
    def to_dict(self) -> dict:
        return {
            "source": self.source,
            "cuboids": [
                {
                    "rotation": self.rotation[i].tolist(),
                    "translation": self.translation[i].tolist(),
                    "half_size": self.half_size[i].tolist(),
                    "existence": float(self.existence[i]),
                    "index": int(self.index[i]),
                    "ancestors": int(self.ancestors[i]),
                }
                for i in range(len(self))
            ],
            "normalization": {"center": self.center.tolist(), "scale": self.scale},
        }

    @classmethod
    def from_dict(cls, d: dict, source: str = "cuboid JSON") -> "CuboidSet":
        if not isinstance(d, dict) or "cuboids" not in d:
            raise ValueError(f"{source}: expected an object with a 'cuboids' list")
        cubs = d["cuboids"]
        keys = ("rotation", "translation", "half_size", "existence", "index", "ancestors")
        for i, c in enumerate(cubs):
            missing = [k for k in keys if k not in c]
            if missing:
                raise ValueError(f"{source}: cuboid {i} lacks the key(s) {missing}")
        norm = d.get("normalization", {"center": [0, 0, 0], "scale": 1.0})

        def col(k, width):
            return np.array([c[k] for c in cubs], dtype=np.float64).reshape(len(cubs), width)

        return cls(
            col("rotation", 4), col("translation", 3), col("half_size", 3),
            np.array([c["existence"] for c in cubs], dtype=np.float64),
            np.array([c["index"] for c in cubs], dtype=np.int64),
            [int(c["ancestors"]) for c in cubs], d.get("source", ""), norm["center"], norm["scale"],
        )

    def save_json(self, path: str | Path, extra: dict | None = None) -> None:
        """Write atomically (temporary file, then rename). `extra` adds top-level keys."""
        from fine2coarse.files import atomic_write_json

        atomic_write_json(path, {**self.to_dict(), **(extra or {})}, indent=1)

    @classmethod
    def load_json(cls, path: str | Path) -> "CuboidSet":
        path = Path(path)
        try:
            d = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as e:
            raise ValueError(f"{path}: not a readable cuboid JSON file ({e})") from None
        return cls.from_dict(d, source=str(path))
