"""Non-learned baselines of the reconstruction table, scored by the same metrics code as the network.

    single_box   one oriented bounding box per shape: the coarsest abstraction there is.
    kmeans_obb   k-means on the shape's surface and volume points into κ_min clusters, one oriented box per
                 cluster: the abstraction a user would try first, at the network's cuboid budget.

The third baseline, `fixed_count`, is learned: the same network trained with the constant target
function Γ(φ) = κ_min from epoch 0 (`schedule=constant`), i.e. without the fine-to-coarse schedule.
It is a checkpoint, evaluated by evaluate.py exactly like the fine-to-coarse one.

Both functions take a prepared shape (the dict of PreparedDataset.load: `surface_points`,
`volume_points`, ...) in the normalised frame and return a CuboidSet with γ = 1.
"""

from __future__ import annotations

import numpy as np
import torch

from fine2coarse.cuboids import CuboidSet
from fine2coarse.data.sampling import subsample
from fine2coarse.geometry import oriented_bounding_box

NAMES = ("single_box", "kmeans_obb")

# DECISION: k-means sees at most this many points of each kind (seeded subsets), the size of the
# network's input; more points change the clusters very little and cost time.
KMEANS_POINTS = 2048


def _obb(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Oriented box of one point set: the smaller of the PCA-frame and the axis-aligned box.

    DECISION: the axis-aligned frame is a candidate because the data sets are axis-aligned (the paper's
    assumption), so an upright part gets its upright box even when its PCA axes are tilted.
    """
    pts = torch.as_tensor(np.asarray(points, dtype=np.float64))[None]  # (1, P, 3)
    r, t, s = oriented_bounding_box(pts, torch.eye(3, dtype=torch.float64)[None, None])
    return r[0].numpy(), t[0].numpy(), s[0].numpy()


def _check(shape: dict, keys: tuple[str, ...]) -> None:
    for key in keys:
        if key not in shape or len(shape[key]) == 0:
            raise ValueError(f"{shape.get('source', 'shape')}: prepared shape lacks non-empty '{key}'")


def _set(boxes: list, shape: dict) -> CuboidSet:
    r, t, s = (np.array([b[k] for b in boxes]) for k in range(3))
    return CuboidSet.from_boxes(t, s, r, source=str(shape.get("source", "")), center=shape.get("center", np.zeros(3)),
                                scale=float(shape.get("scale", 1.0)), up_rotation=shape.get("up_rotation"))


def single_box(shape: dict) -> CuboidSet:
    """One oriented bounding box of the shape's surface points."""
    _check(shape, ("surface_points",))
    return _set([_obb(shape["surface_points"])], shape)


def kmeans_obb(shape: dict, k: int, seed: int = 0) -> CuboidSet:
    """k oriented boxes: k-means (scikit-learn, seeded) on surface + volume points, one box per cluster.

    Volume points make the clusters cover the interior, so the boxes fill the shape instead of
    wrapping patches of its surface. A cluster's box bounds all its points, surface and volume.
    """
    from sklearn.cluster import KMeans

    _check(shape, ("surface_points",))
    if k < 1:
        raise ValueError(f"kmeans_obb: k = {k}, expected at least 1 cluster")
    rng = np.random.default_rng(seed)
    parts = [subsample(np.asarray(shape["surface_points"], dtype=np.float64), KMEANS_POINTS, rng)]
    if "volume_points" in shape and len(shape["volume_points"]):
        parts.append(subsample(np.asarray(shape["volume_points"], dtype=np.float64), KMEANS_POINTS, rng))
    points = np.concatenate(parts)
    k = min(k, len(points))
    labels = KMeans(n_clusters=k, n_init=4, random_state=seed).fit_predict(points)
    boxes = [_obb(points[labels == c]) for c in range(k) if np.any(labels == c)]
    return _set(boxes, shape)
