"""Shape retrieval on the cuboid abstraction (the paper's section "Shape Clustering and Retrieval").

"[We] compute the pairwise Euclidean distances of these vectors": the feature f(shape) of
`clustering.shape_feature` (gamma-weighted [r, t, s] over the global cuboid slots), and for a query q its
k nearest shapes by |f(q) - f(x)|_2, the query itself left out.

Quality against known sub-types:
    precision@k = mean over queries of |{neighbours with the query's sub-type}| / k
over the queries whose sub-type is known. A random ranking scores about the share of the query's
sub-type in the collection; compare against that (`chance_precision`).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from scipy.spatial.distance import cdist

from fine2coarse.cuboids import CuboidSet
from fine2coarse.downstream.clustering import shape_features


def nearest_neighbours(
    features: np.ndarray, k: int = 5, queries: Sequence[int] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The k nearest shapes of each query by Euclidean distance, the query itself excluded.

    features (S, D); queries: shape positions (default: all). -> neighbours (Q, k) positions, distances (Q, k).
    Ties are broken by the smaller position (stable sort).
    """
    features = np.asarray(features, dtype=np.float64)
    S = len(features)
    queries = np.arange(S) if queries is None else np.asarray(queries, dtype=np.int64)
    if not 1 <= k <= S - 1:
        raise ValueError(f"retrieval: k = {k} must be between 1 and the number of other shapes ({S - 1})")
    if len(queries) and (queries.min() < 0 or queries.max() >= S):
        raise ValueError(f"retrieval: query positions must lie in [0, {S - 1}], got {queries.tolist()}")
    D = cdist(features[queries], features)  # (Q, S)
    D[np.arange(len(queries)), queries] = np.inf
    order = np.argsort(D, axis=1, kind="stable")[:, :k]
    return order, np.take_along_axis(D, order, 1)


def precision_at_k(neighbours: np.ndarray, queries: Sequence[int], subtypes: Sequence[str]) -> float:
    """Mean share of each query's neighbours with the query's sub-type (queries of unknown sub-type skipped)."""
    vals = [
        np.mean([subtypes[j] == subtypes[q] for j in row]) for q, row in zip(queries, neighbours) if subtypes[q]
    ]
    if not vals:
        raise ValueError("retrieval precision: no query has a known sub-type")
    return float(np.mean(vals))


def chance_precision(queries: Sequence[int], subtypes: Sequence[str]) -> float:
    """Expected precision@k of a random ranking: mean over queries of (same sub-type others) / (others)."""
    counts = Counter(subtypes)
    S = len(subtypes)
    vals = [(counts[subtypes[q]] - 1) / (S - 1) for q in queries if subtypes[q]]
    return float(np.mean(vals)) if vals else float("nan")


@dataclass
class Retrieval:
    queries: np.ndarray
    neighbours: np.ndarray
    distances: np.ndarray
    k: int
    sources: list = field(default_factory=list)
    subtypes: list = field(default_factory=list)
    precision: float | None = None
    chance: float | None = None

    def to_dict(self) -> dict:
        return {
            "k": self.k,
            "feature": "gamma * [r, t, s] over the global cuboid slots",
            "queries": [
                {
                    "source": self.sources[q],
                    "subtype": self.subtypes[q],
                    "neighbours": [
                        {"source": self.sources[j], "subtype": self.subtypes[j], "distance": float(d)}
                        for j, d in zip(row, dist)
                    ],
                }
                for q, row, dist in zip(self.queries, self.neighbours, self.distances)
            ],
            "precision_at_k": self.precision,
            "chance_precision": self.chance,
        }


def retrieve(
    cuboid_sets: Sequence[CuboidSet],
    k: int = 5,
    queries: Sequence[int] | None = None,
    subtypes: Sequence[str] | None = None,
    slots: np.ndarray | None = None,
) -> Retrieval:
    """Top-k neighbours of the queries (default: every shape) in the collection, with precision@k."""
    features, _ = shape_features(cuboid_sets, slots)
    queries = np.arange(len(cuboid_sets)) if queries is None else np.asarray(queries, dtype=np.int64)
    neighbours, distances = nearest_neighbours(features, k, queries)
    subtypes = [str(t) for t in subtypes] if subtypes is not None else [""] * len(cuboid_sets)
    if len(subtypes) != len(cuboid_sets):
        raise ValueError(f"retrieve: {len(subtypes)} sub-types for {len(cuboid_sets)} shapes")
    result = Retrieval(queries, neighbours, distances, k, [cs.source for cs in cuboid_sets], subtypes)
    if any(subtypes[q] for q in queries):
        result.precision = precision_at_k(neighbours, queries, subtypes)
        result.chance = chance_precision(queries, subtypes)
    return result
