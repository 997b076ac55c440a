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
     "normalization": {"center": [x, y, z], "scale": s[, "up_rotation": [[...], [...], [...]]]}}

The set owns its frame. Cuboids are in the normalised frame of the input,

    normalised = R_up (original - center) / scale      (data/normalize.py; R_up turns the input's up axis into +y)

and `center`, `scale` and `up_rotation` (R_up, (3, 3)) travel with the set, so `in_original_frame()` is correct
on its own. JSON without "up_rotation" (every file written before it existed, and every y-up input) loads with
R_up = identity.

Arrays, DECISION: a CuboidSet is numpy (float64), because it is what the library passes around, writes and
compares; the geometry (geometry.py, merge.py, metrics.py, losses.py) is torch, because it is batched and
differentiated. The boundary is this class: a consumer that works in torch converts once at its entry with
`tensors()` (float64 by default) and back once at its exit, never per step; the numpy questions asked of one set
(`axes()`, `nearest_cuboid(points)`, `in_original_frame()`) are methods here that do the one round trip inside,
so the downstream tasks stay numpy. `from_boxes` builds a set from numpy or torch arrays alike.
"""

from __future__ import annotations

import dataclasses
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
    up_rotation: np.ndarray = field(default_factory=lambda: np.eye(3))  # R_up (3, 3), see the module docstring

    def __post_init__(self) -> None:
        # shapes are checked here (a clear message, not numpy's reshape error); values where they are used (merge,
        # metrics) and where they are written (save_json refuses NaN)
        arrays = {}
        for name, cols, dtype in (("rotation", 4, np.float64), ("translation", 3, np.float64),
                                  ("half_size", 3, np.float64), ("existence", 0, np.float64), ("index", 0, np.int64)):
            try:
                a = np.asarray(getattr(self, name), dtype=dtype)
            except (TypeError, ValueError):
                raise ValueError(f"CuboidSet: {name} is not an array of numbers") from None
            M = len(arrays["rotation"]) if arrays else (a.size // 4 if a.ndim <= 1 else len(a))
            want = (M, cols) if cols else (M,)
            if a.size != int(np.prod(want)) or (a.ndim > 1 and a.shape[-1] != (cols or 1)) or a.ndim > 2 or (
                    not arrays and a.ndim <= 1 and a.size % 4):
                raise ValueError(f"CuboidSet: {name} has shape {a.shape}, expected {want}"
                                 + ("" if not arrays else f" for the {M} cuboids of rotation"))
            arrays[name] = a.reshape(want)
        self.rotation, self.translation, self.half_size = arrays["rotation"], arrays["translation"], arrays["half_size"]
        self.existence, self.index = arrays["existence"], arrays["index"]
        M = len(self.rotation)
        if not self.ancestors:
            self.ancestors = [1 << int(i) for i in self.index]
        self.ancestors = [int(a) for a in self.ancestors]
        if len(self.ancestors) != M:
            raise ValueError(f"CuboidSet: {len(self.ancestors)} ancestors for {M} cuboids")
        self.center = np.asarray(self.center, dtype=np.float64).reshape(3)
        self.scale = float(self.scale)
        self.up_rotation = np.eye(3) if self.up_rotation is None else np.asarray(self.up_rotation, dtype=np.float64)
        if self.up_rotation.shape != (3, 3):
            raise ValueError(f"CuboidSet: up_rotation of shape {self.up_rotation.shape}, expected (3, 3)")

    @classmethod
    def from_boxes(cls, centres, half_sizes, rotations=None, existence=None, index=None, **frame) -> "CuboidSet":
        """A set from box centres (M, 3) and half sizes (M, 3) (numpy or torch); rotations (M, 4) unit quaternions
        (default: identity), existence (M,) (default 1), index (M,) (default 0..M-1); `frame` takes the other
        fields (ancestors, source, center, scale, up_rotation)."""
        centres = _numpy(centres).reshape(-1, 3)
        M = len(centres)
        rotations = np.tile([1.0, 0.0, 0.0, 0.0], (M, 1)) if rotations is None else _numpy(rotations)
        existence = np.ones(M) if existence is None else _numpy(existence)
        index = np.arange(M) if index is None else _numpy(index)
        return cls(rotations, centres, _numpy(half_sizes), existence, index, **frame)

    @property
    def has_up_rotation(self) -> bool:
        """Whether R_up is other than the identity (the input's up axis was not +y)."""
        return not np.array_equal(self.up_rotation, np.eye(3))

    def __len__(self) -> int:
        return len(self.rotation)

    # ---------------------------------------------------------------------------------------------
    def subset(self, keep) -> "CuboidSet":
        """The cuboids selected by a boolean mask or an index array."""
        keep = np.asarray(keep)
        if keep.dtype == bool:
            keep = np.flatnonzero(keep)
        elif keep.size == 0:  # an empty list of positions (numpy reads it as floats)
            keep = keep.astype(np.int64)
        return dataclasses.replace(
            self, rotation=self.rotation[keep], translation=self.translation[keep], half_size=self.half_size[keep],
            existence=self.existence[keep], index=self.index[keep], ancestors=[self.ancestors[i] for i in keep],
        )

    def reindexed(self, index) -> "CuboidSet":
        """The same cuboids with new global indices (M,) and the unmerged ancestor masks 1 << index that go with
        them (e.g. part boxes numbered like a consistent network would, downstream/part_boxes.rank_index)."""
        index = np.asarray(index, dtype=np.int64).reshape(len(self))
        return dataclasses.replace(self, index=index, ancestors=[1 << int(i) for i in index])

    def existing(self, threshold: float = 0.5) -> "CuboidSet":
        """The cuboids with gamma > threshold (the paper keeps gamma > 0.5)."""
        return self.subset(self.existence > threshold)

    def in_original_frame(self) -> "CuboidSet":
        """The same cuboids in the input mesh's own frame: original = R_up^T normalised * scale + center, and
        each cuboid's axes turn by R_up^T as well. The result's frame is the identity."""
        rotation, translation = self.rotation.copy(), self.translation
        if self.has_up_rotation:
            import torch

            from fine2coarse.geometry import matrix_to_quaternion

            Rt = self.up_rotation.T
            rotation = matrix_to_quaternion(torch.as_tensor(Rt[None] @ self.axes())).numpy()
            translation = translation @ Rt.T
        return dataclasses.replace(
            self, rotation=rotation, translation=translation * self.scale + self.center,
            half_size=self.half_size * self.scale, existence=self.existence.copy(), index=self.index.copy(),
            ancestors=list(self.ancestors), center=np.zeros(3), scale=1.0, up_rotation=np.eye(3),
        )

    def normalization(self) -> dict:
        """{"center", "scale"[, "up_rotation"]} of the frame, as JSON writes it (up_rotation only when not identity)."""
        out = {"center": self.center.tolist(), "scale": self.scale}
        if self.has_up_rotation:
            out["up_rotation"] = self.up_rotation.tolist()
        return out

    def axes(self) -> np.ndarray:
        """The cuboids' rotation matrices R(q) (M, 3, 3), float64: column k is local axis k in the set's frame."""
        import torch

        from fine2coarse.geometry import quaternion_to_matrix

        return quaternion_to_matrix(torch.as_tensor(self.rotation, dtype=torch.float64)).numpy()

    def nearest_cuboid(self, points) -> np.ndarray:
        """For points (N, 3) the position (N,) of the cuboid each is nearest to, by distance to the cuboid's surface
        (also from inside; geometry.point_cuboid_distance), in float64. The rule of the surplus cuboids
        (abstraction.py) and of refine.part_changes."""
        import torch

        from fine2coarse.geometry import point_cuboid_distance

        if len(self) == 0:
            raise ValueError(f"nearest_cuboid: the cuboid set of {self.source or 'this shape'!r} is empty")
        r, t, s = self.tensors(torch.float64)
        pts = torch.as_tensor(np.asarray(points, dtype=np.float64)).reshape(1, -1, 3)
        return point_cuboid_distance(pts, r, t, s).argmin(-1)[0].numpy()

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
            "normalization": self.normalization(),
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
        # R_up: under "normalization"; files of `abstract` before it moved there have it at the top level
        up = norm.get("up_rotation", d.get("up_rotation"))

        def col(k, width):
            return np.array([c[k] for c in cubs], dtype=np.float64).reshape(len(cubs), width)

        try:
            return cls(
                col("rotation", 4), col("translation", 3), col("half_size", 3),
                np.array([c["existence"] for c in cubs], dtype=np.float64),
                np.array([c["index"] for c in cubs], dtype=np.int64),
                [int(c["ancestors"]) for c in cubs], source=d.get("source", ""), center=norm["center"],
                scale=norm["scale"], up_rotation=up,
            )
        except (KeyError, TypeError, ValueError) as e:
            raise ValueError(f"{source}: malformed cuboid JSON ({type(e).__name__}: {e})") from None

    def save_json(self, path: str | Path, extra: dict | None = None) -> None:
        """Write atomically (temporary file, then rename). `extra` adds top-level keys. NaN or infinite cuboid
        parameters are refused (JSON has no NaN; a reader would get none)."""
        from fine2coarse.files import atomic_write_json

        for name in ("rotation", "translation", "half_size", "existence"):
            if not np.isfinite(getattr(self, name)).all():
                raise ValueError(f"{path}: {self.source or 'cuboid set'}: {name} holds NaN or infinite values; "
                                 "expected finite cuboids to write")
        atomic_write_json(path, {**self.to_dict(), **(extra or {})}, indent=1)

    @classmethod
    def load_json(cls, path: str | Path) -> "CuboidSet":
        path = Path(path)
        try:
            d = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as e:
            raise ValueError(f"{path}: not a readable cuboid JSON file ({e})") from None
        return cls.from_dict(d, source=str(path))


def _numpy(a) -> np.ndarray:
    """numpy of an array-like or a (CPU or GPU, possibly requiring grad) torch tensor."""
    if hasattr(a, "detach"):
        a = a.detach().cpu().numpy()
    return np.asarray(a)
