"""Merging primitives: the paper's greedy post-processing that turns predicted cuboids C into the abstraction Ĉ.

Paper, section "Merging primitives". Only cuboids with existence γ > 0.5 take part. For every pair
(C_i, C_j) the oriented bounding box BB_ij of both is computed and scored by the volume ratio

    V^ratio_ij = (V(C_i) + V(C_j)) / V(BB_ij)                                        (merge ratio)

V^ratio > 1 means the two overlap along an axis, V^ratio ≈ 1 that they touch along a face. The pair
with the largest ratio is merged while V^ratio > θ_merge: C_i ← BB_ij with γ_i = 1, C_j is dropped,
and the merged cuboid takes part in the later rounds. The ratio is computed on cuboids whose half
sizes are enlarged by ε_size ("to counteract inaccurate alignment of thin cuboids").

Every final cuboid keeps a bit mask of the predicted cuboids it came from (the paper's binary
ancestor encoding): bit m is set when the predicted cuboid with global index m was merged into it.
Masks are Python ints, so any number of latents fits.

    >>> merged = merge_cuboids(cuboid_set, threshold=1.2, eps_size=0.01)

Greedy merging is deterministic and the pair it picks in a round does not depend on θ_merge; θ_merge
only decides when to stop. So the merges for a lower threshold extend those for a higher one, and
`MergeTrace` records the sequence once and gives the result for any θ_merge (the merge sweep).

BB_ij is the minimal-volume oriented box of the pair's 16 corners (geometry.minimal_bounding_box: every
box with a face flush with a face of their convex hull, and the cuboids' own frames). A box among a few
candidate frames only (the cuboids' frames and the PCA frame) is an upper bound that misses the paper's
motivating case: two equal cuboids twisted by 45 degrees about a shared long axis have V_ratio =
1 / cos^2(pi/8) = 1.17 with the minimal box, 1.00 in either cuboid's frame.

Pair scoring is vectorised: the first round scores all K(K-1)/2 pairs in one batched bounding-box
call; after a merge only the K-1 pairs of the merged cuboid are re-scored, and BB_ij of the un-enlarged
cuboids is computed only for the pair that merges.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
import torch

from fine2coarse.cuboids import CuboidSet
from fine2coarse.geometry import corners, cuboids_minimal_box, volume

# Guards for degenerate cuboids: a half size below MIN_HALF_SIZE counts as MIN_HALF_SIZE in the ratio,
# and a bounding-box volume never drops below MIN_VOLUME, so a flat or collapsed cuboid gives a finite ratio.
MIN_HALF_SIZE = 1e-6
MIN_VOLUME = 1e-18
# The most cuboids one merge takes: config's largest kappa_max. Merging scores O(K^2) pair boxes (300 cuboids:
# minutes), so a larger set is refused rather than left to run.
MAX_CUBOIDS = 256


@dataclass
class MergeStep:
    """One greedy merge: cuboid `keep` (a position in the γ > 0.5 set) absorbed cuboid `drop` at this ratio."""

    keep: int
    drop: int
    ratio: float
    rotation: np.ndarray  # (4,) the merged cuboid BB_ij
    translation: np.ndarray  # (3,)
    half_size: np.ndarray  # (3,)


@dataclass
class MergeTrace:
    """The greedy merge sequence of one shape, down to `stop_below`. `at(θ)` replays it for any θ >= stop_below."""

    initial: CuboidSet  # the cuboids with γ > 0.5, in their original order
    steps: list = field(default_factory=list)
    stop_below: float = 1.0

    def groups(self, threshold: float) -> np.ndarray:
        """For each initial cuboid, the position in `at(threshold)` of the cuboid it ended in. -> (K,) int."""
        merged = self.at(threshold)
        out = np.full(len(self.initial), -1, dtype=np.int64)
        for k, mask in enumerate(merged.ancestors):
            for i, a in enumerate(self.initial.ancestors):
                if a & mask:
                    out[i] = k
        return out

    def at(self, threshold: float) -> CuboidSet:
        """Ĉ for θ_merge = threshold: the prefix of merges whose ratio exceeds it."""
        if threshold < self.stop_below - 1e-12:
            raise ValueError(
                f"merge trace was recorded down to theta_merge={self.stop_below}; cannot replay {threshold}"
            )
        r = self.initial.rotation.copy()
        t = self.initial.translation.copy()
        s = self.initial.half_size.copy()
        g = self.initial.existence.copy()
        anc = list(self.initial.ancestors)
        alive = np.ones(len(self.initial), dtype=bool)
        for step in self.steps:
            if not step.ratio > threshold:
                break
            i, j = step.keep, step.drop
            r[i], t[i], s[i], g[i] = step.rotation, step.translation, step.half_size, 1.0
            anc[i] = anc[i] | anc[j]
            alive[j] = False
        keep = np.flatnonzero(alive)
        return dataclasses.replace(self.initial, rotation=r[keep], translation=t[keep], half_size=s[keep],
                                   existence=g[keep], index=self.initial.index[keep], ancestors=[anc[k] for k in keep])


def _enlarged(half_size: torch.Tensor, eps_size: float) -> torch.Tensor:
    return half_size.clamp_min(MIN_HALF_SIZE) + eps_size


def _pairs(rotation, translation, half_size, pairs):
    i, j = pairs[:, 0], pairs[:, 1]
    return (torch.stack([rotation[i], rotation[j]], 1), torch.stack([translation[i], translation[j]], 1),
            torch.stack([half_size[i], half_size[j]], 1))  # (P, 2, 4), (P, 2, 3), (P, 2, 3)


def pair_ratio_values(rotation: torch.Tensor, translation: torch.Tensor, half_size: torch.Tensor, pairs: torch.Tensor,
                      eps_size: float, skip_below: float | None = None) -> torch.Tensor:
    """V^ratio of a batch of pairs (see pair_ratios), without the merged boxes. -> (P,)

    skip_below: pairs that cannot exceed this ratio get an upper bound of their ratio instead (still <= skip_below)
    and no box search. The bound is (V(C_i) + V(C_j)) / V(hull), as the convex hull of the 16 corners lies in
    every bounding box. Greedy merging only needs the exact ratio of pairs above its stopping threshold.
    """
    r2, t2, s2 = _pairs(rotation, translation, half_size, pairs)
    big = _enlarged(s2, eps_size)
    both = volume(big).sum(1)  # (P,)
    todo = torch.ones(len(pairs), dtype=torch.bool)
    ratio = torch.empty(len(pairs), dtype=both.dtype)
    if skip_below is not None and len(pairs):
        hull = torch.as_tensor(_hull_volumes(corners(r2, t2, big).reshape(-1, 16, 3).numpy()), dtype=both.dtype)
        upper = both / hull.clamp_min(MIN_VOLUME)
        todo = upper > skip_below
        ratio[~todo] = upper[~todo]
    if bool(todo.any()):
        _, _, s_bb_big = cuboids_minimal_box(r2[todo], t2[todo], big[todo])
        ratio[todo] = both[todo] / volume(s_bb_big).clamp_min(MIN_VOLUME)
    return ratio


def _hull_volumes(points: np.ndarray) -> np.ndarray:
    """Volume of the convex hull of each point set (S, P, 3); 0 where the points span no volume."""
    from scipy.spatial import ConvexHull, QhullError

    out = np.zeros(len(points))
    for k, p in enumerate(points):
        try:
            out[k] = ConvexHull(p).volume
        except (QhullError, ValueError):
            out[k] = 0.0
    return out


def merged_box(rotation: torch.Tensor, translation: torch.Tensor, half_size: torch.Tensor, i: int, j: int):
    """BB_ij of the un-enlarged cuboids i and j: rotation (4,), translation (3,), half_size (3,)."""
    r2, t2, s2 = _pairs(rotation, translation, half_size, torch.tensor([[i, j]]))
    r, t, s = cuboids_minimal_box(r2, t2, s2)
    return r[0], t[0], s[0]


def pair_ratios(
    rotation: torch.Tensor, translation: torch.Tensor, half_size: torch.Tensor, pairs: torch.Tensor, eps_size: float
):
    """V^ratio and the merged box BB_ij for a batch of pairs.

    rotation (K, 4), translation (K, 3), half_size (K, 3) float64; pairs (P, 2) long.
    Returns ratio (P,), and the bounding box of the *un-enlarged* pair: rotation (P, 4), translation (P, 3),
    half_size (P, 3).

    DECISION: the ratio uses cuboids enlarged by ε_size (the paper), but the merged cuboid is the bounding
    box of the cuboids as predicted, so merging never grows the abstraction by ε_size.
    """
    ratio = pair_ratio_values(rotation, translation, half_size, pairs, eps_size)
    r_bb, t_bb, s_bb = cuboids_minimal_box(*_pairs(rotation, translation, half_size, pairs))
    return ratio, r_bb, t_bb, s_bb



def set_pair_ratios(cuboid_set: CuboidSet, eps_size: float, pairs=None) -> np.ndarray:
    """V^ratio (P,) of pairs of one CuboidSet's cuboids (`pair_ratios`, cuboids enlarged by ε_size).

    pairs: (P, 2) indices into the set; default every pair i < j (in `torch.triu_indices` order)."""
    r, t, s = (torch.as_tensor(a, dtype=torch.float64) for a in (cuboid_set.rotation, cuboid_set.translation,
                                                                  cuboid_set.half_size))
    M = len(cuboid_set)
    pairs = torch.triu_indices(M, M, 1).T if pairs is None else torch.as_tensor(pairs, dtype=torch.long).reshape(-1, 2)
    if len(pairs) == 0:
        return np.zeros(0)
    return pair_ratios(r, t, s, pairs, eps_size)[0].numpy()


def largest_pair_ratio(cuboid_set: CuboidSet, eps_size: float) -> float:
    """The largest V^ratio over all pairs of the set (the ratio of the first greedy merge); NaN below 2 cuboids.

    A shape merges at θ_merge exactly when this is above θ_merge."""
    ratios = set_pair_ratios(cuboid_set, eps_size)
    return float(ratios.max()) if len(ratios) else float("nan")

def merge_trace(cuboid_set: CuboidSet, stop_below: float, eps_size: float,
                existence_threshold: float = 0.5) -> MergeTrace:
    """Run the greedy merge on the cuboids with γ > existence_threshold until the best ratio is <= stop_below."""
    if not isinstance(cuboid_set, CuboidSet):
        raise ValueError(f"merge: cuboid_set is a {type(cuboid_set).__name__}, expected a CuboidSet")
    for name, v in (("eps_size", eps_size), ("threshold", stop_below), ("existence_threshold", existence_threshold)):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not np.isfinite(v):
            raise ValueError(f"merge: {name} = {v!r}, expected a finite number")
    if eps_size < 0:
        raise ValueError(f"eps_size = {eps_size}: expected a non-negative enlargement of the half sizes")
    if not np.isfinite(cuboid_set.existence).all():
        raise ValueError(f"{cuboid_set.source or 'cuboid set'}: existence holds NaN or infinite values, cannot merge")
    initial = cuboid_set.existing(existence_threshold)
    trace = MergeTrace(initial=initial, stop_below=float(stop_below))
    K = len(initial)
    if K < 2:
        return trace
    if K > MAX_CUBOIDS:
        raise ValueError(f"{initial.source or 'cuboid set'}: {K} cuboids to merge, expected at most {MAX_CUBOIDS} "
                         "(merging scores every pair)")
    r = torch.as_tensor(initial.rotation, dtype=torch.float64).clone()
    t = torch.as_tensor(initial.translation, dtype=torch.float64).clone()
    s = torch.as_tensor(initial.half_size, dtype=torch.float64).clone()
    if not (torch.isfinite(r).all() and torch.isfinite(t).all() and torch.isfinite(s).all()):
        raise ValueError(f"{initial.source or 'cuboid set'}: non-finite cuboid parameters, cannot merge")
    # DECISION: a half size of 0 is merged (MIN_HALF_SIZE above), a negative one or a zero quaternion is refused.
    if bool((s < 0).any()):
        raise ValueError(f"{initial.source or 'cuboid set'}: negative half_size, cannot merge; "
                         "expected half extents >= 0")
    if bool((r.norm(dim=-1) <= 1e-12).any()):
        raise ValueError(f"{initial.source or 'cuboid set'}: a zero quaternion, cannot merge; "
                         "expected non-zero (w, x, y, z)")
    # Tie-break between equal ratios: the lower (i, j) pair in row-major order wins (argmax takes the first).
    iu = torch.triu_indices(K, K, offset=1).T  # (P, 2), i < j
    ratio = torch.full((K, K), -torch.inf, dtype=torch.float64)
    ratio[iu[:, 0], iu[:, 1]] = pair_ratio_values(r, t, s, iu, eps_size, skip_below=stop_below)
    alive = torch.ones(K, dtype=torch.bool)
    vol = volume(s)
    while alive.sum() > 1:
        flat = int(torch.argmax(ratio))
        i, j = divmod(flat, K)
        best = float(ratio[i, j])
        if not best > stop_below:
            break
        # DECISION: the larger of the two (by volume; ties: the earlier one) plays C_i and keeps its global
        # index, so a merged cuboid carries the index of its dominant part.
        keep, drop = (i, j) if vol[i] >= vol[j] else (j, i)
        r[keep], t[keep], s[keep] = merged_box(r, t, s, i, j)
        vol[keep] = volume(s[keep])
        alive[drop] = False
        trace.steps.append(MergeStep(keep, drop, best, r[keep].numpy().copy(), t[keep].numpy().copy(),
                                     s[keep].numpy().copy()))
        ratio[drop, :] = -torch.inf
        ratio[:, drop] = -torch.inf
        others = torch.nonzero(alive).flatten()
        others = others[others != keep]
        if len(others) == 0:
            break
        lo = torch.minimum(others, torch.tensor(keep))
        hi = torch.maximum(others, torch.tensor(keep))
        pairs = torch.stack([lo, hi], 1)
        ratio[lo, hi] = pair_ratio_values(r, t, s, pairs, eps_size, skip_below=stop_below)
    return trace


def merge_cuboids(cuboid_set: CuboidSet, threshold: float, eps_size: float) -> CuboidSet:
    """Ĉ: the cuboids with γ > 0.5, greedily merged while the best V^ratio exceeds θ_merge = threshold.

    Merged cuboids get γ = 1 and the OR of their parts' ancestor masks; the rest keep their parameters.
    The result is in the same frame and carries the same source and normalisation as the input.
    """
    return merge_trace(cuboid_set, threshold, eps_size).at(threshold)
