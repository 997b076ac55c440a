"""inside.py
---------
The robust inside test: the generalised winding number (Jacobson et al. 2013),

    w(q) = sum_f Omega_f(q) / (4 pi)

the signed solid angle of every triangle f seen from q, summed. w = 1 inside a closed, outward-oriented
surface, 0 outside, and it degrades gracefully on meshes with holes, several overlapping pieces or
flipped parts (a point is inside where the surface "mostly" wraps around it). A point is inside when
|w| > 1/2. DECISION: |w| rather than w, so a mesh whose orientation is inverted everywhere is still
filled (ray parity and trimesh's `contains` need watertight input; the winding number does not).

libigl's `fast_winding_number` (Barnes-Hut tree) evaluates the 128^3 = 2.1M grid centres in about
a second or two; points outside the mesh's bounding box are outside and are not evaluated.
"""

from __future__ import annotations

import numpy as np

from fine2coarse import grid


def winding_number(vertices: np.ndarray, faces: np.ndarray, queries: np.ndarray) -> np.ndarray:
    """Generalised winding number w of queries (Q, 3) w.r.t. the triangles (F, 3). -> (Q,) float64."""
    import igl

    V = np.ascontiguousarray(vertices, dtype=np.float64)
    F = np.ascontiguousarray(faces, dtype=np.int64)
    Q = np.ascontiguousarray(queries, dtype=np.float64).reshape(-1, 3)
    if len(Q) == 0 or len(F) == 0:
        return np.zeros(len(Q))
    return np.asarray(igl.fast_winding_number(V, F, Q))


def inside(vertices: np.ndarray, faces: np.ndarray, queries: np.ndarray, margin: float = 1e-9) -> np.ndarray:
    """Bool (Q,): |w(q)| > 1/2. Points outside the bounding box (+margin) are outside without evaluation."""
    Q = np.asarray(queries, dtype=np.float64).reshape(-1, 3)
    V = np.asarray(vertices, dtype=np.float64)
    out = np.zeros(len(Q), dtype=bool)
    if len(V) == 0 or len(faces) == 0:
        return out
    lo, hi = V.min(0) - margin, V.max(0) + margin
    box = np.all((Q >= lo) & (Q <= hi), axis=1)
    if box.any():
        out[box] = np.abs(winding_number(V, faces, Q[box])) > 0.5
    return out


def occupancy_grid(vertices: np.ndarray, faces: np.ndarray, resolution: int = grid.RESOLUTION) -> np.ndarray:
    """Occupancy of the evaluation grid's cell centres (grid.grid_points, 'ij' order). -> bool (res^3,).

    The mesh must be in the normalised frame (inside [-0.5, 0.5]^3).
    """
    c = grid.cell_centres(resolution)
    V = np.asarray(vertices, dtype=np.float64)
    lo, hi = V.min(0), V.max(0)
    # only the cells whose centres lie in the bounding box need the winding number
    idx = [np.nonzero((c >= lo[a]) & (c <= hi[a]))[0] for a in range(3)]
    occ = np.zeros((resolution,) * 3, dtype=bool)
    if any(len(i) == 0 for i in idx):
        return occ.ravel()
    sub = np.stack(np.meshgrid(c[idx[0]], c[idx[1]], c[idx[2]], indexing="ij"), -1).reshape(-1, 3)
    w = winding_number(V, faces, sub)
    occ[np.ix_(idx[0], idx[1], idx[2])] = (np.abs(w) > 0.5).reshape(len(idx[0]), len(idx[1]), len(idx[2]))
    return occ.ravel()
