"""Builders and checks shared by the tests: the identity quaternion, hand-made and random cuboids, a prepared dataset
writer, and `assert_close` (shapes first, then values).

    from common import IDENTITY, assert_close, boxes, random_cuboids, write_prepared
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import torch

from fine2coarse.cuboids import CuboidSet

IDENTITY = [1.0, 0.0, 0.0, 0.0]  # the identity rotation as a unit quaternion (w, x, y, z)


def identity_quaternions(M: int) -> np.ndarray:
    """(M, 4) identity quaternions."""
    return np.tile(IDENTITY, (M, 1))


def quat_z(deg: float) -> list[float]:
    """The unit quaternion (w, x, y, z) of a rotation by `deg` degrees about z."""
    a = np.radians(deg) / 2
    return [np.cos(a), 0.0, 0.0, np.sin(a)]


def boxes(centres, halves, rotations=None, existence=None, index=None) -> CuboidSet:
    """A CuboidSet of M boxes: centres (M, 3), half sizes (M, 3), rotations (M, 4) (default identity), existence (M,)
    (default 1), global indices (M,) (default 0..M-1)."""
    M = len(centres)
    return CuboidSet(
        np.array(rotations if rotations is not None else [IDENTITY] * M, dtype=float),
        np.array(centres, dtype=float),
        np.array(halves, dtype=float),
        np.ones(M) if existence is None else np.array(existence, dtype=float),
        np.arange(M) if index is None else np.array(index),
    )


def aabbs(lo, hi) -> CuboidSet:
    """Axis-aligned boxes from their lower (M, 3) and upper (M, 3) corners."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return boxes((lo + hi) / 2, (hi - lo) / 2)


def random_cuboids(B: int = 2, M: int = 3, seed: int = 0, dtype=torch.float64, half_size=(0.05, 0.35),
                   device: str | torch.device = "cpu"):
    """Random batched cuboids: rotation (B, M, 4) unit quaternions, translation (B, M, 3) in [-0.3, 0.3), half sizes
    (B, M, 3) in [half_size[0], half_size[1]). Drawn on the CPU from `seed` and moved to `device`, so every device
    gets the same values."""
    from fine2coarse.geometry import normalize_quaternion

    g = torch.Generator().manual_seed(seed)
    r = normalize_quaternion(torch.randn(B, M, 4, generator=g, dtype=dtype))
    t = (torch.rand(B, M, 3, generator=g, dtype=dtype) - 0.5) * 0.6
    lo, hi = half_size
    s = lo + (hi - lo) * torch.rand(B, M, 3, generator=g, dtype=dtype)
    return r.to(device), t.to(device), s.to(device)


def _numpy(x) -> np.ndarray:
    return x.detach().cpu().numpy() if isinstance(x, torch.Tensor) else np.asarray(x)


def assert_close(actual, expected, rtol: float = 1e-7, atol: float = 0.0, msg: str = "") -> None:
    """`actual` equals `expected` in shape, then in value (numpy's assert_allclose; tensors on any device)."""
    a, e = _numpy(actual), _numpy(expected)
    assert a.shape == e.shape, f"{msg + ': ' if msg else ''}shape {a.shape}, expected {e.shape}"
    np.testing.assert_allclose(a, e, rtol=rtol, atol=atol, err_msg=msg)


# -------------------------------------------------------------------------------------------------
# A prepared dataset (the data contract: manifest.csv + one npz per shape) of synthetic tables
def assert_same_mesh(a, b) -> None:
    """Two generated labelled meshes are identical: vertices, faces and face labels, exactly."""
    np.testing.assert_array_equal(a.vertices, b.vertices)
    np.testing.assert_array_equal(a.faces, b.faces)
    np.testing.assert_array_equal(a.face_labels, b.face_labels)


def table_shape(seed: int, n_surface: int = 4096, n_volume: int = 2048) -> tuple[dict, CuboidSet]:
    """The npz arrays of one synthetic table (a top and four legs, exact occupancy) and its exact boxes."""
    from synthetic_shapes import sample_union, table_boxes

    from fine2coarse import grid
    from fine2coarse.metrics import grid_occupancy

    t, s = table_boxes(np.random.default_rng(seed))
    surf, lab, vol = sample_union(t, s, n_surface, n_volume, seed=seed)
    exact = CuboidSet(identity_quaternions(len(t)), t, s, np.ones(len(t)), np.arange(len(t)))
    shape = {
        "surface_points": surf.numpy(), "surface_normals": np.zeros_like(surf.numpy()),
        "surface_labels": lab.numpy().astype(np.int16), "part_names": np.array(["top", "leg", "leg", "leg", "leg"]),
        "volume_points": vol.numpy(), "occupancy": grid.pack(grid_occupancy(exact)),
        "center": np.zeros(3), "scale": np.float64(1.0), "category": "table", "source": f"synthetic/table_{seed}",
        "subtype": "",
    }
    return shape, exact


def write_prepared(root: Path, n_train: int = 6, n_test: int = 3) -> Path:
    """A prepared dataset folder of synthetic tables following the data contract (manifest.csv + one npz per shape)."""
    rows = []
    for i in range(n_train + n_test):
        shape, _ = table_shape(100 + i)
        rel = f"table/table_{i}.npz"
        (root / "table").mkdir(parents=True, exist_ok=True)
        np.savez(root / rel, **shape)
        rows.append({"source": shape["source"], "status": "ok", "reason": "", "category": "table",
                     "split": "train" if i < n_train else "test", "file": rel, "subtype": ""})
    with open(root / "manifest.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return root
