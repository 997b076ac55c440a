"""Shape clustering on the cuboid abstraction (the paper's section "Shape Clustering and Retrieval").

The paper's feature: "we concatenate the cuboid parameters [r, t, s] into a single vector and multiply
them with their corresponding existence probability gamma". Because the global cuboid index is consistent
across a collection, slot m of the vector always describes latent l_c^m::

    f(shape) = [ gamma_1 [r_1, t_1, s_1], gamma_2 [r_2, t_2, s_2], ..., gamma_G [r_G, t_G, s_G] ]   (10 G,)

over the G global cuboid slots (the indices present in the collection, or those given). A slot the
shape has no cuboid for (a pruned latent) is all zeros, as gamma = 0 would make it. Then k-means with
k = 5 (scikit-learn, `n_init=10`, seeded).

DECISIONS
- Use the *unmerged* predictions (every active latent with its soft gamma): only there is gamma a
  probability and every slot a single latent. A set with two cuboids of one index (a merged set whose
  indices repeat) is rejected with a clear error.
- A cuboid's parameters are not unique: q and -q are the same rotation, and the 24 rotations of a box
  onto itself permute its axes (and half sizes) without changing the cuboid (references.md section 9).
  By default the feature uses the parameters as predicted, as the paper does, with only the sign fixed
  (w >= 0): one latent tends to keep its own parameterisation across shapes. `canonical=True` rewrites
  every cuboid in the form whose rotation is closest to the identity (`canonical_parameters`); measured on
  the reference part boxes (24 shapes per category, k = 3 / 5, purity against sub-types) it helps chairs
  (0.50 / 0.79 vs 0.42 / 0.58) and tables (0.67 / 0.75 vs 0.46 / 0.67) and hurts airplanes (0.58 / 0.75
  vs 0.96 / 0.83), whose oriented boxes are already ordered by extent and whose swept wings sit near the
  45-degree switch of that form.
- The figure caption of the paper writes [r, t, s, gamma]; `append_existence=True` appends gamma_m to
  each slot for that reading. The default follows the text (no extra gamma).

Quality against known sub-types (the procedural generators record each shape's `subtype`):
    purity = (1 / S) sum_clusters max_subtype |cluster & subtype|      (1 = every cluster is one sub-type)
plus the adjusted Rand index and normalised mutual information of scikit-learn, which, unlike purity,
do not reward more clusters.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from fine2coarse.cuboids import CuboidSet

SLOT_WIDTH = 10  # r (4) + t (3) + s (3)


def _box_symmetries() -> np.ndarray:
    """The 24 signed permutation matrices with det +1: the rotations that map a box onto itself."""
    import itertools

    mats = []
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1.0, -1.0), repeat=3):
            P = np.zeros((3, 3))
            P[list(perm), range(3)] = signs
            if np.linalg.det(P) > 0:
                mats.append(P)
    return np.array(mats)


BOX_SYMMETRIES = _box_symmetries()  # (24, 3, 3)


def canonical_parameters(cuboids: CuboidSet) -> tuple[np.ndarray, np.ndarray]:
    """Per cuboid the equivalent (rotation, half_size) whose rotation matrix is closest to the identity.

    R' = R P for the box symmetry P maximising trace(R P); the local axis k of R' is axis perm(k) of R,
    so half_size'_k = half_size_perm(k). -> rotation (M, 4) with w >= 0, half_size (M, 3).
    """
    import torch

    from fine2coarse import geometry

    R = cuboids.axes()  # (M, 3, 3)
    cand = np.einsum("mij,pjk->mpik", R, BOX_SYMMETRIES)  # (M, 24, 3, 3)
    best = np.trace(cand, axis1=2, axis2=3).argmax(1)  # (M,)
    P = BOX_SYMMETRIES[best]  # (M, 3, 3)
    R_new = cand[np.arange(len(R)), best]
    half = np.einsum("mjk,mj->mk", np.abs(P), cuboids.half_size)  # column k of P picks the old axis
    q = geometry.matrix_to_quaternion(torch.as_tensor(R_new)).numpy()
    return q, half


def collection_slots(cuboid_sets: Sequence[CuboidSet]) -> np.ndarray:
    """The sorted global indices present in a collection (the G feature slots)."""
    if not cuboid_sets:
        raise ValueError("cuboid features: the collection is empty")
    return np.unique(np.concatenate([np.asarray(cs.index, dtype=np.int64) for cs in cuboid_sets]))


def shape_feature(
    cuboids: CuboidSet, slots: np.ndarray, append_existence: bool = False, canonical: bool = False
) -> np.ndarray:
    """f(shape) for one cuboid set: gamma_m [r_m, t_m, s_m] per slot. -> (10 G,) or (11 G,)."""
    name = cuboids.source or "shape"
    if len(cuboids) == 0:
        raise ValueError(f"cuboid features: the cuboid set of {name!r} is empty")
    index = np.asarray(cuboids.index, dtype=np.int64)
    counts = Counter(index.tolist())
    dup = [i for i, c in counts.items() if c > 1]
    if dup:
        raise ValueError(
            f"cuboid features: {name!r} has several cuboids with global index {dup[0]}; the feature needs one "
            "cuboid per latent (pass the unmerged predictions)"
        )
    slots = np.asarray(slots, dtype=np.int64)
    pos = {int(g): k for k, g in enumerate(slots)}
    unknown = [int(i) for i in index if int(i) not in pos]
    if unknown:
        raise ValueError(f"cuboid features: {name!r} has global index {unknown[0]}, which is not among the slots")
    width = SLOT_WIDTH + int(append_existence)
    out = np.zeros((len(slots), width))
    if canonical:
        q, half = canonical_parameters(cuboids)
    else:
        q = np.where(cuboids.rotation[:, :1] < 0, -cuboids.rotation, cuboids.rotation)  # w >= 0
        half = cuboids.half_size
    gamma = cuboids.existence[:, None]
    params = np.concatenate([q, cuboids.translation, half], 1) * gamma  # (M, 10)
    if append_existence:
        params = np.concatenate([params, gamma], 1)
    out[[pos[int(i)] for i in index]] = params
    return out.reshape(-1)


def shape_features(
    cuboid_sets: Sequence[CuboidSet], slots: np.ndarray | None = None, append_existence: bool = False,
    canonical: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Features of a collection. -> (features (S, 10 G), slots (G,))."""
    slots = collection_slots(cuboid_sets) if slots is None else np.asarray(slots, dtype=np.int64)
    return np.stack([shape_feature(cs, slots, append_existence, canonical) for cs in cuboid_sets]), slots


def kmeans(features: np.ndarray, k: int = 5, seed: int = 0) -> np.ndarray:
    """k-means (scikit-learn, 10 restarts, seeded) on the features (S, D). -> (S,) cluster ids 0..k-1."""
    from sklearn.cluster import KMeans

    features = np.asarray(features, dtype=np.float64)
    if features.ndim != 2 or len(features) == 0:
        raise ValueError(f"k-means: expected a non-empty (shapes, dims) feature matrix, got {features.shape}")
    if not 1 <= k <= len(features):
        raise ValueError(f"k-means: k = {k} must be between 1 and the number of shapes ({len(features)})")
    return KMeans(n_clusters=k, n_init=10, random_state=seed).fit_predict(features)


def purity(clusters: Sequence[int], subtypes: Sequence[str]) -> float:
    """(1 / S) sum_c max_t |c & t| over the shapes with a known sub-type (non-empty string)."""
    pairs = [(c, t) for c, t in zip(clusters, subtypes) if t]
    if not pairs:
        raise ValueError("cluster purity: no shape has a known sub-type")
    per_cluster: dict = {}
    for c, t in pairs:
        per_cluster.setdefault(c, Counter())[t] += 1
    return sum(max(cnt.values()) for cnt in per_cluster.values()) / len(pairs)


@dataclass
class Clustering:
    """Result of `cluster_shapes`: cluster id per shape, and agreement with sub-types where known."""

    clusters: np.ndarray
    k: int
    slots: np.ndarray
    features: np.ndarray
    sources: list = field(default_factory=list)
    subtypes: list = field(default_factory=list)
    purity: float | None = None
    adjusted_rand: float | None = None
    nmi: float | None = None

    def members(self) -> list[list[int]]:
        """Shape positions per cluster, cluster 0 first."""
        return [np.flatnonzero(self.clusters == c).tolist() for c in range(self.k)]

    def to_dict(self) -> dict:
        return {
            "k": self.k,
            "feature": "gamma * [r, t, s] over the global cuboid slots",
            "slots": [int(s) for s in self.slots],
            "shapes": [
                {"source": s, "subtype": t, "cluster": int(c)}
                for s, t, c in zip(self.sources, self.subtypes, self.clusters)
            ],
            "clusters": [[self.sources[i] for i in m] for m in self.members()],
            "purity": self.purity,
            "adjusted_rand": self.adjusted_rand,
            "nmi": self.nmi,
        }


def cluster_shapes(
    cuboid_sets: Sequence[CuboidSet],
    k: int = 5,
    subtypes: Sequence[str] | None = None,
    seed: int = 0,
    slots: np.ndarray | None = None,
    append_existence: bool = False,
    canonical: bool = False,
) -> Clustering:
    """Features, k-means, and (where `subtypes` are known) purity, adjusted Rand index and NMI."""
    features, slots = shape_features(cuboid_sets, slots, append_existence, canonical)
    clusters = kmeans(features, k, seed)
    subtypes = [str(t) for t in subtypes] if subtypes is not None else [""] * len(cuboid_sets)
    if len(subtypes) != len(cuboid_sets):
        raise ValueError(f"cluster_shapes: {len(subtypes)} sub-types for {len(cuboid_sets)} shapes")
    result = Clustering(clusters, k, slots, features, [cs.source for cs in cuboid_sets], subtypes)
    known = [i for i, t in enumerate(subtypes) if t]
    if known:
        from sklearn.metrics import adjusted_rand_score, normalized_mutual_info_score

        result.purity = purity(clusters, subtypes)
        truth = [subtypes[i] for i in known]
        result.adjusted_rand = float(adjusted_rand_score(truth, clusters[known]))
        result.nmi = float(normalized_mutual_info_score(truth, clusters[known]))
    return result
