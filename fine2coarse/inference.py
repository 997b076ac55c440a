"""Using a trained network: predict cuboids for point clouds.

    >>> from fine2coarse.checkpoints import load_model
    >>> model, cfg, meta = load_model("data_samples/checkpoints/chair.pt")   # doctest: +SKIP
    >>> out = predict(model, points)             # points (B, N, 3) in the normalised frame   # doctest: +SKIP
    >>> sets = predict_cuboid_sets(model, [pts_a, pts_b], sources=["a", "b"])   # doctest: +SKIP

`predict` returns every *active* latent's cuboid (unmerged): rotation (B, M, 4), translation (B, M, 3),
half_size (B, M, 3), existence (B, M) gamma, existence_logit (B, M) and index (M,), the global latent
index of each cuboid. The encoder runs in its deterministic mode (FPS from the point furthest from the
centroid), so the same points give the same cuboids.
"""

from __future__ import annotations

import numpy as np
import torch

from fine2coarse.cuboids import CuboidSet
from fine2coarse.model import Fine2CoarseNet


def model_device(model: torch.nn.Module) -> torch.device:
    return next(model.parameters()).device


@torch.no_grad()
def predict(model: Fine2CoarseNet, surface_points) -> dict[str, torch.Tensor]:
    """Cuboids of all active latents. surface_points (B, N, 3) tensor or array -> dict (see module docstring)."""
    pts = torch.as_tensor(surface_points, dtype=torch.float32, device=model_device(model))
    if pts.ndim == 2:
        pts = pts[None]
    if pts.ndim != 3 or pts.shape[-1] != 3:
        raise ValueError(f"predict: expected surface points of shape (B, N, 3), got {tuple(pts.shape)}")
    was_training = model.training
    model.eval()
    try:
        out = model(pts)  # eval mode: deterministic FPS
    finally:
        model.train(was_training)
    return out


def fit_point_count(points: np.ndarray, n: int, seed: int = 0) -> np.ndarray:
    """A fixed-size subset of a point cloud: n points without replacement (with replacement if fewer)."""
    points = np.asarray(points, dtype=np.float32)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
        raise ValueError(f"expected a non-empty point cloud of shape (P, 3), got {points.shape}")
    if len(points) == n:
        return points
    rng = np.random.default_rng(seed)
    idx = rng.choice(len(points), n, replace=len(points) < n)
    return points[np.sort(idx)]


def predict_cuboid_sets(
    model: Fine2CoarseNet,
    points_list,
    sources=None,
    centers=None,
    scales=None,
    batch_size: int = 16,
    num_points: int | None = None,
    seed: int = 0,
) -> list[CuboidSet]:
    """One unmerged CuboidSet (all active latents, with their gamma) per point cloud in the normalised frame.

    points_list: a sequence of (P_i, 3) arrays; each is brought to `num_points` (default cfg.num_points) by a
    seeded subset. sources / centers / scales (optional, one per cloud) are copied into the sets so that
    `CuboidSet.in_original_frame()` works.
    """
    n = num_points or model.cfg.num_points
    clouds = [fit_point_count(p, n, seed) for p in points_list]
    out: list[CuboidSet] = []
    for start in range(0, len(clouds), batch_size):
        batch = np.stack(clouds[start:start + batch_size])
        pred = predict(model, torch.from_numpy(batch))
        pred = {k: v.detach().cpu().double().numpy() for k, v in pred.items()}
        index = pred["index"].astype(np.int64)
        for b in range(len(batch)):
            i = start + b
            out.append(
                CuboidSet(
                    pred["rotation"][b], pred["translation"][b], pred["half_size"][b], pred["existence"][b], index,
                    source=sources[i] if sources is not None else "",
                    center=centers[i] if centers is not None else np.zeros(3),
                    scale=float(scales[i]) if scales is not None else 1.0,
                )
            )
    return out
