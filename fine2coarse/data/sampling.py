"""sampling.py
-----------
The paper's training samples of a shape (section "CUBOID SHAPE ABSTRACTION"):

- X_S, surface points with normals (and part labels where known): uniform over the surface area.
  A face f is chosen with probability A_f / sum A, then a point uniform in the triangle,
      x = (1 - sqrt(u)) a + sqrt(u) (1 - v) b + sqrt(u) v c,   u, v ~ U[0, 1),
  and its normal is the face normal (exact for the flat faces of procedural shapes).
- X_V, points uniform inside the shape: rejection sampling in the bounding box with the robust
  inside test of inside.py (accepted with probability vol / vol(box), so the accepted points are
  uniform in the volume).

`subsample` is the one seeded subset of a point set that the evaluation and the downstream tasks draw (the
Chamfer distance's ground truth, k-means' points, the symmetry parts). The network's input has its own rule
(inference.fit_point_count: exactly n points, with replacement when there are fewer, in stored order), as have
training's batch sampler (data/dataset.py) and prepare's subset of a point cloud (indices shared by points, normals
and labels); those rules are what the shipped checkpoints and data_samples/ were made with.
"""

from __future__ import annotations

import numpy as np

from fine2coarse.data.inside import inside


def subsample(points, n: int, rng: np.random.Generator, always_draw: bool = False) -> np.ndarray:
    """At most n of points (P, ...): all of them as they are when P <= n, else n drawn without replacement by
    `rng.choice(P, n, replace=False)`, in the order drawn. always_draw: draw when P == n too (a permutation)."""
    P = len(points)
    if P < n or (P == n and not always_draw):
        return points
    return points[rng.choice(P, n, replace=False)]


def face_areas_normals(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Areas (F,) and unit normals (F, 3) of triangles (a zero-area face gets a zero normal)."""
    V = np.asarray(vertices, dtype=np.float64)
    a, b, c = V[faces[:, 0]], V[faces[:, 1]], V[faces[:, 2]]
    cross = np.cross(b - a, c - a)
    norm = np.linalg.norm(cross, axis=1)
    return norm / 2, cross / np.maximum(norm, 1e-300)[:, None]


def sample_surface(vertices, faces, count: int, rng: np.random.Generator, face_labels=None):
    """X_S: -> points (count, 3) float32, normals (count, 3) float32, labels (count,) int16 (-1 unknown)."""
    V = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    area, normal = face_areas_normals(V, F)
    total = area.sum()
    if not np.isfinite(total) or total <= 0:
        raise ValueError("cannot sample the surface: total area is zero")
    f = rng.choice(len(F), size=count, p=area / total)
    u, v = rng.random(count), rng.random(count)
    su = np.sqrt(u)
    w0, w1, w2 = 1 - su, su * (1 - v), su * v
    P = w0[:, None] * V[F[f, 0]] + w1[:, None] * V[F[f, 1]] + w2[:, None] * V[F[f, 2]]
    labels = np.full(count, -1, dtype=np.int16) if face_labels is None else np.asarray(face_labels, np.int16)[f]
    return P.astype(np.float32), normal[f].astype(np.float32), labels


def sample_volume(vertices, faces, count: int, rng: np.random.Generator, cells: np.ndarray | None = None,
                  max_candidates: int = 4_000_000, first_batch: int | None = None):
    """X_V: `count` points uniform inside the shape (float32 (count, 3)).

    Candidates are uniform in the bounding box, or, given `cells` (K, 3) of the evaluation grid that
    cover the whole inside (`inside.candidate_cells`), uniform in those cells (a cell drawn uniformly,
    then a point uniform in it: uniform over their union). Candidates that pass the inside test are
    kept, so the points are uniform over the inside either way.

    first_batch: the number of candidates tried first (default max(4 count, 20000)); later batches
    follow the measured acceptance. A caller that knows the acceptance (a watertight shape's volume
    over its box's, `expected_batch`) tries about what it needs, the fewest winding numbers.

    Raises ValueError when the surface encloses no volume that the winding number can find (an open
    sheet, for instance): none of the first 200k candidates, or fewer than `count` of max_candidates.
    """
    from fine2coarse import grid

    V = np.asarray(vertices, dtype=np.float64)
    lo, hi = V.min(0), V.max(0)
    step = 2 * grid.EXTENT / grid.RESOLUTION

    def propose(k):
        if cells is None or len(cells) == 0:
            return lo + (hi - lo) * rng.random((k, 3))
        pick = cells[rng.integers(0, len(cells), k)]
        return -grid.EXTENT + (pick + rng.random((k, 3))) * step

    got, tried, n = [], 0, 0
    batch = max(4 * count, 20000) if first_batch is None else max(1, int(first_batch))
    while n < count and tried < max_candidates:
        q = propose(batch)
        # the inside test in order, stopping once `count` are in: the points kept are the first `count` inside
        # ones either way (the generator draws the whole batch), with fewer winding numbers
        done, at = 0, n
        while done < batch and at < count:
            rate = (at - n) / done if done else 0.5
            k = batch - done if rate <= 0 else min(batch - done, max(2048, int(1.25 * (count - at) / rate)))
            keep = q[done:done + k][inside(V, faces, q[done:done + k])]
            got.append(keep)
            at += len(keep)
            done += k
        n = at
        if n >= count:
            break
        tried += batch
        if n == 0 and tried >= 200_000:
            break  # nothing inside after 200k tries: give up early
        if n < count:  # grow the batch to what the measured acceptance needs
            rate = max(n / tried, 1.0 / max_candidates)
            batch = max(1, int(min(max_candidates - tried, 8 * batch, max(batch, 1.2 * (count - n) / rate))))
    if n < count:
        frac = n / max(tried, 1)
        raise ValueError(
            f"no enclosed volume: {n} of {tried} candidate samples were inside (fraction {frac:.2g}); "
            "the surface does not wrap around any volume"
        )
    return np.concatenate(got)[:count].astype(np.float32)


def expected_batch(vertices, faces, count: int, margin: float = 1.15) -> int | None:
    """Candidates in the bounding box that give about `count` inside points: margin x count x
    vol(box) / vol(shape), with the shape's volume from the divergence theorem (exact for a closed,
    outward-oriented mesh). None when the volume is not positive (not closed: use the default)."""
    V = np.asarray(vertices, dtype=np.float64)
    T = V[np.asarray(faces, dtype=np.int64)]
    vol = float(np.einsum("ij,ij->i", T[:, 0], np.cross(T[:, 1], T[:, 2])).sum() / 6.0)
    box = float(np.prod(V.max(0) - V.min(0)))
    if not vol > 0 or not box > 0:
        return None
    return int(np.ceil(margin * count * box / min(vol, box))) + 64


def estimate_normals(points: np.ndarray, k: int = 16) -> np.ndarray:
    """Normals of a point cloud (N, 3) -> (N, 3): the smallest principal axis of each point's k nearest
    neighbours. DECISION: oriented away from the centroid, which is right for convex-ish parts only;
    point clouds are used for co-segmentation, where the normals do not enter."""
    from scipy.spatial import cKDTree

    P = np.asarray(points, dtype=np.float64)
    k = min(k, len(P))
    _, nn = cKDTree(P).query(P, k=k)
    nb = P[nn] - P[nn].mean(1, keepdims=True)  # (N, k, 3)
    cov = np.einsum("nki,nkj->nij", nb, nb)
    _, vecs = np.linalg.eigh(cov)
    n = vecs[:, :, 0]
    flip = np.einsum("ni,ni->n", n, P - P.mean(0)) < 0
    n[flip] *= -1
    return n.astype(np.float32)
