"""The point-cloud encoder (paper, "Local shape features"; after 3DILG, Zhang et al. 2022).

    X_S (B, P, 3) --furthest point sampling--> N centres c (B, N, 3)
                  --K nearest neighbours----> patches (B, N, K, 3), offsets x - c
                  --sin/cos embedding + PointNet, max over K--> patch features (B, N, D)
                  + positional embedding of c                   -> f_l (B, N, D)

Letters: B batch, P input points, N centres, K neighbours, D token width. The neighbourhood of a
centre includes the centre itself (its offset is 0), as in 3DILG.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn


def furthest_point_sampling(points: Tensor, n: int, start: Tensor | None = None) -> Tensor:
    """Indices of n furthest-point-sampled points. points (B, P, 3) -> (B, n) int64.

    The first point is `start` (B,) when given (training draws it at random), else the point furthest
    from the centroid (deterministic, used in evaluation). Each next point maximises the distance to the
    points chosen so far; ties go to the lowest index (torch.argmax).
    """
    B, P, _ = points.shape
    if n > P:
        raise ValueError(f"furthest_point_sampling: asked for {n} centres from only {P} points")
    pts = points.detach()
    arange = torch.arange(B, device=pts.device)
    if start is None:
        far = ((pts - pts.mean(1, keepdim=True)) ** 2).sum(-1).argmax(-1)
    else:
        far = torch.as_tensor(start, dtype=torch.long, device=pts.device).reshape(B)
    idx = torch.empty(B, n, dtype=torch.long, device=pts.device)
    dist = torch.full((B, P), float("inf"), dtype=pts.dtype, device=pts.device)
    for i in range(n):
        idx[:, i] = far
        d = ((pts - pts[arange, far][:, None, :]) ** 2).sum(-1)
        dist = torch.minimum(dist, d)
        far = dist.argmax(-1)
    return idx


def k_nearest_neighbours(centres: Tensor, points: Tensor, k: int) -> Tensor:
    """Indices of the k nearest points of every centre. centres (B, N, 3), points (B, P, 3) -> (B, N, k)."""
    with torch.no_grad():
        d = torch.cdist(centres, points)  # (B, N, P)
        return d.topk(k, dim=-1, largest=False, sorted=True).indices


def gather_points(points: Tensor, idx: Tensor) -> Tensor:
    """points (B, P, C) gathered at idx (B, ...) -> (B, ..., C)."""
    B = points.shape[0]
    flat = idx.reshape(B, -1)
    out = torch.gather(points, 1, flat[..., None].expand(-1, -1, points.shape[-1]))
    return out.reshape(*idx.shape, points.shape[-1])


class FourierEmbedding(nn.Module):
    """[x, sin(2^k pi x), cos(2^k pi x)] for k = 0..L-1 on each axis (NeRF/3DILG). (..., 3) -> (..., 3 + 6L)."""

    def __init__(self, num_frequencies: int = 8):
        super().__init__()
        self.register_buffer("freqs", (2.0 ** torch.arange(num_frequencies)) * math.pi, persistent=False)
        self.out_dim = 3 + 6 * num_frequencies

    def forward(self, x: Tensor) -> Tensor:
        a = (x[..., None] * self.freqs).flatten(-2)  # (..., 3L)
        return torch.cat([x, a.sin(), a.cos()], -1)


class PatchEncoder(nn.Module):
    """FPS + KNN + a small PointNet per patch + centre embedding: X_S (B, P, 3) -> f_l (B, N, D), centres (B, N, 3)."""

    def __init__(self, num_centres: int, num_neighbours: int, width: int, hidden: int, num_frequencies: int = 8):
        super().__init__()
        self.num_centres, self.num_neighbours = num_centres, num_neighbours
        self.embed = FourierEmbedding(num_frequencies)
        e = self.embed.out_dim
        # The local PointNet: a shared MLP on each neighbour, max-pooled over the K neighbours, then an MLP.
        self.local_mlp = nn.Sequential(nn.Linear(e, hidden), nn.ReLU(), nn.Linear(hidden, hidden))
        self.global_mlp = nn.Sequential(nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(), nn.Linear(hidden, width))
        self.centre_embedding = nn.Linear(e, width)

    def group(self, points: Tensor, start: Tensor | None = None):
        """Centres (B, N, 3) and neighbour offsets (B, N, K, 3). No gradient flows through the choice."""
        idx = furthest_point_sampling(points, self.num_centres, start)
        centres = gather_points(points, idx)
        nbr = k_nearest_neighbours(centres, points, self.num_neighbours)
        return centres, gather_points(points, nbr) - centres[:, :, None, :]

    def forward(self, points: Tensor, start: Tensor | None = None) -> tuple[Tensor, Tensor]:
        """points (B, P, 3), optional FPS start indices (B,) -> f_l (B, N, D), centres (B, N, 3).

        Without `start`, FPS starts deterministically in eval mode and at a random point (global torch RNG)
        in training mode.
        """
        if points.ndim != 3 or points.shape[-1] != 3:
            raise ValueError(f"PatchEncoder: expected surface points of shape (B, P, 3), got {tuple(points.shape)}")
        if start is None and self.training:
            start = torch.randint(points.shape[1], (points.shape[0],), device=points.device)
        centres, offsets = self.group(points, start)
        h = self.local_mlp(self.embed(offsets)).max(dim=2).values  # (B, N, hidden)
        f_l = self.global_mlp(h) + self.centre_embedding(self.embed(centres))
        return f_l, centres
