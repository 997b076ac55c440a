"""The training losses (paper, "Loss Formulation", Eqs. 1-4 after Paschalidou et al. 2019, and L_abs).

Letters: B batch, N target points, M (active) cuboids, J samples per cuboid. Distances are Euclidean,
unsquared, as the paper writes them.

    Eq. 1   L_{P->X} = sum_m (S_m / J) sum_j gamma_m Delta_j^m,      Delta_j^m = min_x ||x - p_j^m||     (Eq. 2)
    Eq. 3   L_{X->P} = mean_i sum_k Delta_i^(k) gamma_(k) prod_{j<k} (1 - gamma_(j))
            with the M distances of point x_i sorted ascending (k-th closest cuboid (k)), and
    Eq. 4   Delta_i^m = min_{p in P^m} ||x_i - p||   ("sampled"), or the exact point-cuboid distance ("analytic")
            L_surf = alpha L_{P->X}(P_S, X_S) + beta L_{X->P}(X_S, P_S)     S_m = surface area
            L_vol  = alpha L_{P->X}(P_V, X_V) + beta L_{X->P}(X_V, P_V)     S_m = volume
            L_abs  = sum_m BCE(logit_m, t_m),  t_m = 1 for the Gamma(phi) cuboids of largest gamma
            L      = lambda_vol L_vol + lambda_surf L_surf + lambda_abs L_abs

Every term is averaged over the batch. Memory: the nearest neighbours are found in chunks of the (B, M*J, N)
and (B, N, M*J) squared-distance matrices without autograd, then the distances to the chosen neighbours are
recomputed with autograd (the same value and the same gradient as differentiating through the min, since
the min's gradient flows only to its argmin). Nothing of size B*M*J*N*3 is ever built; the largest temporary
is one chunk (CHUNK_ELEMENTS).
"""

from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor

from fine2coarse import geometry

# Elements of one chunk of a squared-distance matrix. DECISION: 1 MiB of float32; measured on 2 cores, chunks of
# 64 MiB ran twice as slow (every fresh large buffer is page-faulted in), and below 64 KiB the loop overhead shows.
CHUNK_ELEMENTS = 1 << 18


# DECISION: on the CPU the nearest target point of every cuboid sample (Eq. 2) comes from a k-d tree of the
# targets (scipy's cKDTree, exact) rather than from the chunked distance matrix: cpu preset (B 4, 1024 samples,
# 1024 points), 1 thread, 15 ms instead of 35 ms per term on a busy 2-core machine, the same indices
# (benchmarks/bench_train.py, "nearest"). "matmul" restores the matrix path (the one used on GPUs).
CPU_NEAREST = "kdtree"


def _kdtree_nearest(samples: Tensor, points: Tensor) -> Tensor:
    """Index (B, R) into N of the point of `points` (B, N, 3) nearest to each of `samples` (B, R, 3)."""
    from scipy.spatial import cKDTree

    s = samples.detach().to(torch.float64).numpy()
    x = points.detach().to(torch.float64).numpy()
    idx = [cKDTree(x[b]).query(s[b], k=1, workers=1)[1] for b in range(len(s))]
    return torch.from_numpy(np.stack(idx).astype(np.int64))


def _norm(v: Tensor) -> Tensor:
    """||v|| over the last axis, with a zero (not NaN) gradient at v = 0."""
    sq = (v * v).sum(-1)
    return torch.where(sq > 0, sq.clamp_min(1e-30).sqrt(), torch.zeros_like(sq))


def _augmented(a: Tensor, b: Tensor) -> tuple[Tensor, Tensor]:
    """[a, 1, |a|^2] and [-2b, |b|^2, 1]: their product is the squared distance |a - b|^2 in one matmul.

    a (B, R, 3), b (B, C, 3) -> (B, R, 5), (B, C, 5).
    """
    one_a, one_b = a.new_ones(*a.shape[:-1], 1), b.new_ones(*b.shape[:-1], 1)
    return (torch.cat([a, one_a, (a * a).sum(-1, keepdim=True)], -1),
            torch.cat([-2 * b, (b * b).sum(-1, keepdim=True), one_b], -1))


@torch.no_grad()
def nearest_indices(prim_points: Tensor, points: Tensor, x_to_p: bool = True,
                    chunk_elements: int = CHUNK_ELEMENTS):
    """Nearest-neighbour indices between cuboid samples and target points, in chunks.

    prim_points (B, M, J, 3), points (B, N, 3) ->
      nearest_x (B, M*J): index in N of the target point closest to each sample p_j^m        (Eq. 2)
      nearest_j (B, N, M): index in J of the sample of cuboid m closest to each point x_i     (Eq. 4)
                           (None when x_to_p is False: the analytic distance replaces Eq. 4)
    Each chunk is one (B, rows, cols) squared-distance matrix from a single batched matmul, reduced
    along its contiguous last axis.
    """
    B, M, J, _ = prim_points.shape
    N = points.shape[1]
    p = prim_points.reshape(B, M * J, 3)
    if CPU_NEAREST == "kdtree" and p.device.type == "cpu":
        nearest_x = _kdtree_nearest(p, points)
    else:
        pa, xb = _augmented(p, points)  # rows: samples, cols: points
        c = max(1, min(M * J, chunk_elements // max(1, B * N)))
        nearest_x = torch.cat([torch.bmm(pa[:, s:s + c], xb.transpose(1, 2)).argmin(-1) for s in range(0, M * J, c)], 1)
    if not x_to_p:
        return nearest_x, None
    xa, pb = _augmented(points, p)  # rows: points, cols: samples
    n = max(1, min(N, chunk_elements // max(1, B * M * J)))
    nearest_j = torch.cat([torch.bmm(xa[:, s:s + n], pb.transpose(1, 2)).view(B, -1, M, J).min(-1).indices
                           for s in range(0, N, n)], 1)
    return nearest_x, nearest_j


def sample_distances(prim_points: Tensor, points: Tensor, x_to_p: bool = True,
                     chunk_elements: int = CHUNK_ELEMENTS):
    """Both nearest distances, differentiable in prim_points (and points).

    prim_points (B, M, J, 3), points (B, N, 3) ->
      delta_p (B, M, J): Delta_j^m = min_x ||x - p_j^m||      (Eq. 2)
      delta_x (B, N, M): Delta_i^m = min_j ||x_i - p_j^m||    (Eq. 4; None when x_to_p is False)
    """
    B, M, J, _ = prim_points.shape
    N = points.shape[1]
    nearest_x, nearest_j = nearest_indices(prim_points, points, x_to_p, chunk_elements)
    p = prim_points.reshape(B, M * J, 3)
    x_nn = torch.gather(points, 1, nearest_x[..., None].expand(-1, -1, 3))  # (B, MJ, 3)
    delta_p = _norm(p - x_nn).view(B, M, J)
    if nearest_j is None:
        return delta_p, None
    flat = (nearest_j + torch.arange(M, device=p.device) * J).view(B, N * M)  # index into MJ
    p_nn = torch.gather(p, 1, flat[..., None].expand(-1, -1, 3)).view(B, N, M, 3)
    delta_x = _norm(points[:, :, None, :] - p_nn)
    return delta_p, delta_x


# -------------------------------------------------------------------------------------------------
# Eq. 1 and Eq. 3
def primitives_to_points(prim_points: Tensor, points: Tensor, gamma: Tensor, size: Tensor,
                         delta_p: Tensor | None = None) -> Tensor:
    """Eq. 1: L_{P->X} = sum_m (S_m / J) sum_j gamma_m min_x ||x - p_j^m||.  -> (B,)

    prim_points (B, M, J, 3), points (B, N, 3), gamma (B, M), size S_m (B, M) used exactly as passed.
    delta_p (B, M, J) may be given when already computed (see sample_distances).
    """
    if delta_p is None:
        delta_p = sample_distances(prim_points, points)[0]
    J = delta_p.shape[-1]
    return (size * gamma * delta_p.sum(-1) / J).sum(-1)


def points_to_primitives(prim_dist: Tensor, gamma: Tensor) -> Tensor:
    """Eq. 3 averaged over the N points: sum_k Delta_i^(k) gamma_(k) prod_{j<k} (1 - gamma_(j)).  -> (B,)

    prim_dist (B, N, M): distance of each point to each cuboid (Eq. 4 or analytic); gamma (B, M).
    For every point the M distances are sorted ascending; gamma_(k) is the existence of its k-th closest
    cuboid, and prod_{j<k}(1 - gamma_(j)) (an exclusive cumulative product) the probability that none of
    the closer cuboids exists: gamma_(k) prod_{j<k}(1 - gamma_(j)) is the probability that the k-th closest
    is the closest existing cuboid.
    """
    d_sorted, order = prim_dist.sort(dim=-1, stable=True)  # (B, N, M)
    g = torch.gather(gamma[:, None, :].expand_as(prim_dist), -1, order)
    none_closer = torch.cumprod(1 - g, dim=-1)
    none_closer = torch.cat([torch.ones_like(none_closer[..., :1]), none_closer[..., :-1]], -1)  # exclusive
    return (d_sorted * g * none_closer).sum(-1).mean(-1)


# -------------------------------------------------------------------------------------------------
# L_surf, L_vol
def samples_per_cuboid(total: int, active: int, minimum: int = 1) -> int:
    """J = ceil(total / active), at least `minimum`: a constant sample density as cuboids are pruned."""
    return max(minimum, math.ceil(total / max(1, active)))


def size_weights(size: Tensor, mode: str = "raw") -> Tensor:
    """S_m for Eq. 1 from the raw area or volume (B, M).

    DECISION: "raw" (the default, the paper's wording) uses the area/volume itself: L_{P->X} is then an
    integral of the distance over the cuboids' surfaces (L_surf) or volumes (L_vol), so a cuboid pays for
    every part of it that lies away from the shape, in proportion to its size. "normalized" divides by
    sum_m S_m over the shape's active cuboids (as superquadric_parsing normalises its area weights): a
    gamma-weighted mean distance on the scale of L_{X->P}. With "normalized" a thin cuboid has a tiny volume
    share and its volume samples cost almost nothing; cpu-preset chairs kept a thin plate under the seat.
    """
    if mode == "raw":
        return size
    if mode == "normalized":
        return size / size.sum(-1, keepdim=True).clamp_min(1e-12)
    raise ValueError(f"size weight mode {mode!r}: expected 'raw' or 'normalized'")


def _sample_per_shape(fn, r, t, s, J, generators):
    """Samples (B, M, J, 3) with one generator per shape (randomness independent of batch composition)."""
    if generators is None:
        return fn(r, t, s, J)
    return torch.cat([fn(r[b:b + 1], t[b:b + 1], s[b:b + 1], J, generator=g) for b, g in enumerate(generators)], 0)


def reconstruction_term(kind: str, rotation: Tensor, translation: Tensor, half_size: Tensor, gamma: Tensor,
                        target: Tensor, J: int, alpha: float, beta: float, x_to_p: str = "sampled",
                        size_mode: str = "raw", generators=None) -> dict[str, Tensor]:
    """L_surf (kind="surf": surface samples, S_m = area) or L_vol (kind="vol": volume samples, S_m = volume).

    rotation (B, M, 4), translation (B, M, 3), half_size (B, M, 3), gamma (B, M), target X (B, N, 3).
    Returns {'p_to_x': (B,), 'x_to_p': (B,), 'total': (B,)} with total = alpha p_to_x + beta x_to_p.
    """
    if kind == "surf":
        prim = _sample_per_shape(geometry._sample_surface, rotation, translation, half_size, J, generators)
        size = geometry.surface_area(half_size)
    elif kind == "vol":
        prim = _sample_per_shape(geometry._sample_volume, rotation, translation, half_size, J, generators)
        size = geometry.volume(half_size)
    else:
        raise ValueError(f"reconstruction term {kind!r}: expected 'surf' or 'vol'")
    if x_to_p not in ("sampled", "analytic"):
        raise ValueError(f"x_to_p_distance {x_to_p!r}: expected 'sampled' or 'analytic'")
    delta_p, delta_x = sample_distances(prim, target, x_to_p=(x_to_p == "sampled"))
    if x_to_p == "analytic":
        # The exact distance to the cuboid's surface (L_surf) or to the solid cuboid (L_vol: P_V fills it).
        delta_x = geometry._point_cuboid_distance(target, rotation, translation, half_size, solid=(kind == "vol"))
    p_to_x = primitives_to_points(prim, target, gamma, size_weights(size, size_mode), delta_p=delta_p)
    x_to_pp = points_to_primitives(delta_x, gamma)
    return {"p_to_x": p_to_x, "x_to_p": x_to_pp, "total": alpha * p_to_x + beta * x_to_pp}


# -------------------------------------------------------------------------------------------------
# L_abs
def abstraction_targets(existence_logits: Tensor, count: int) -> Tensor:
    """t (B, M): 1 for the `count` cuboids of largest gamma in each shape, else 0.

    Ties (equal logits) go to the lower latent position, deterministically (a stable sort).
    """
    B, M = existence_logits.shape
    k = max(0, min(int(count), M))
    order = torch.sort(existence_logits.detach(), dim=-1, descending=True, stable=True).indices
    t = torch.zeros_like(existence_logits)
    t.scatter_(-1, order[:, :k], 1.0)
    return t


def abstraction_loss(existence_logits: Tensor, count: int) -> Tensor:
    """L_abs = sum_m -t_m log gamma_m - (1 - t_m) log(1 - gamma_m), on the logits (stable). -> (B,)"""
    t = abstraction_targets(existence_logits, count)
    return F.binary_cross_entropy_with_logits(existence_logits, t, reduction="none").sum(-1)


# -------------------------------------------------------------------------------------------------
def reconstruction_loss(terms: dict, cfg):
    """L_rec = λ_surf L_surf + λ_vol L_vol of a dict of loss terms (total_loss's, or a log record's floats):
    the reconstruction part of L, without L_abs."""
    return cfg.lambda_surf * terms["L_surf"] + cfg.lambda_vol * terms["L_vol"]


def total_loss(pred: dict, surface_points: Tensor, volume_points: Tensor, cfg, count: int,
               generators=None) -> dict[str, Tensor]:
    """L = lambda_vol L_vol + lambda_surf L_surf + lambda_abs L_abs, every term averaged over the batch.

    pred: the network's output (rotation, translation, half_size, existence, existence_logit; M active
    cuboids). surface_points X_S (B, N, 3), volume_points X_V (B, N_V, 3). count: integer Gamma(phi).
    Returns scalars: loss, L_surf, L_vol, L_abs, surf_p_to_x, surf_x_to_p, vol_p_to_x, vol_x_to_p.
    """
    r, t, s, g = pred["rotation"], pred["translation"], pred["half_size"], pred["existence"]
    J = samples_per_cuboid(cfg.primitive_samples, s.shape[1], cfg.min_samples_per_cuboid)
    common = dict(J=J, alpha=cfg.alpha, beta=cfg.beta, x_to_p=cfg.x_to_p_distance,
                  size_mode=cfg.primitive_size_weight, generators=generators)
    surf = reconstruction_term("surf", r, t, s, g, surface_points, **common)
    vol = reconstruction_term("vol", r, t, s, g, volume_points, **common)
    l_abs = abstraction_loss(pred["existence_logit"], count)
    out = {
        "L_surf": surf["total"].mean(),
        "L_vol": vol["total"].mean(),
        "L_abs": l_abs.mean(),
        "surf_p_to_x": surf["p_to_x"].mean(),
        "surf_x_to_p": surf["x_to_p"].mean(),
        "vol_p_to_x": vol["p_to_x"].mean(),
        "vol_x_to_p": vol["x_to_p"].mean(),
    }
    out["loss"] = reconstruction_loss(out, cfg) + cfg.lambda_abs * out["L_abs"]
    return out
