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
a second; points outside the mesh's bounding box are outside and are not evaluated.
"""

from __future__ import annotations

import numpy as np

from fine2coarse import grid


def winding_number(vertices: np.ndarray, faces: np.ndarray, queries: np.ndarray,
                   max_edge: float | None = 0.05) -> np.ndarray:
    """Generalised winding number w of queries (Q, 3) w.r.t. the triangles (F, 3). -> (Q,) float64.

    DECISION: triangles longer than `max_edge` times the bounding-box diagonal are first split at
    edge midpoints. w is a sum over triangles, so splitting leaves it unchanged, but the Barnes-Hut
    tree of the fast winding number can only approximate far-away clusters of *small* triangles:
    the big flat faces of procedural shapes made it evaluate most triangles exactly. Splitting makes
    the 128^3 grid 2-9x faster (measured on the procedural shapes). None keeps the triangles.
    """
    import igl

    V = np.ascontiguousarray(vertices, dtype=np.float64)
    F = np.ascontiguousarray(faces, dtype=np.int64)
    Q = np.ascontiguousarray(queries, dtype=np.float64).reshape(-1, 3)
    if len(Q) == 0 or len(F) == 0:
        return np.zeros(len(Q))
    if max_edge:
        import trimesh

        diag = float(np.linalg.norm(V.max(0) - V.min(0)))
        V, F = trimesh.remesh.subdivide_to_size(V, F, max_edge=max_edge * diag, max_iter=16)
        V, F = np.ascontiguousarray(V, dtype=np.float64), np.ascontiguousarray(F, dtype=np.int64)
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


def surface_cells(vertices: np.ndarray, faces: np.ndarray, resolution: int = grid.RESOLUTION) -> np.ndarray:
    """Bool (res, res, res): cells that may hold surface (a superset of the cells the triangles meet).

    A cell is marked when it meets a triangle's bounding box and, for triangles larger than a few
    cells, also the triangle's plane: a box of half-size h at c meets the plane n.x = n.a iff
    |n.(c - a)| <= h (|n_x| + |n_y| + |n_z|). So a large slanted face marks a thin layer of cells.
    """
    V = np.asarray(vertices, dtype=np.float64)
    T = V[np.asarray(faces, dtype=np.int64)]  # (F, 3, 3)
    step = 2 * grid.EXTENT / resolution
    lo = np.clip(np.floor((T.min(1) + grid.EXTENT) / step - 1e-6).astype(np.int64), 0, resolution - 1)
    hi = np.clip(np.floor((T.max(1) + grid.EXTENT) / step + 1e-6).astype(np.int64), 0, resolution - 1)
    mark = np.zeros((resolution,) * 3, dtype=bool)
    small = (hi - lo).max(1) <= 2  # at most 3 cells per axis: mark the whole bounding box
    offs = np.array([[i, j, k] for i in range(3) for j in range(3) for k in range(3)])
    cells = lo[small][:, None, :] + offs[None]  # (K, 27, 3)
    cells = cells[np.all(cells <= hi[small][:, None, :], axis=2)]
    mark[cells[:, 0], cells[:, 1], cells[:, 2]] = True
    _mark_plane_cells(mark, T[~small], lo[~small], hi[~small], grid.cell_centres(resolution), step)
    return mark


def _mark_plane_cells(mark, T, lo, hi, c, step, chunk: int = 1 << 21) -> None:
    """Marks, for every triangle of T (K, 3, 3), the cells of its cell box [lo, hi] (K, 3) that meet its plane
    (surface_cells' test, in the same float64 operations: the same cells), all triangles at once in chunks of
    about `chunk` cells."""
    if len(T) == 0:
        return
    n = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])  # (K, 3)
    tol = 0.5 * step * ((np.abs(n[:, 0]) + np.abs(n[:, 1])) + np.abs(n[:, 2])) * (1 + 1e-9)
    dims = hi - lo + 1  # (K, 3)
    size = dims.prod(1)
    ends = np.cumsum(size)
    start = 0
    while start < len(T):  # triangles [start, stop): at least one, about `chunk` cells
        base = ends[start] - size[start]
        stop = max(start + 1, int(np.searchsorted(ends, base + chunk, side="right")))
        t = np.repeat(np.arange(start, stop), size[start:stop])  # (C,) the triangle of each cell
        k = base + np.arange(len(t)) - np.repeat(ends[start:stop] - size[start:stop], size[start:stop])  # 'ij' order
        dy, dz = dims[t, 1], dims[t, 2]
        i, j, m = lo[t, 0] + k // (dy * dz), lo[t, 1] + (k // dz) % dy, lo[t, 2] + k % dz
        a = T[t, 0]
        dist = np.abs(n[t, 0] * (c[i] - a[:, 0]) + n[t, 1] * (c[j] - a[:, 1]) + n[t, 2] * (c[m] - a[:, 2]))
        hit = dist <= tol[t]
        mark[i[hit], j[hit], m[hit]] = True
        start = stop


def occupancy_grid(vertices: np.ndarray, faces: np.ndarray, resolution: int = grid.RESOLUTION) -> np.ndarray:
    """Occupancy of the evaluation grid's cell centres (grid.grid_points, 'ij' order). -> bool (res^3,).

    The mesh must be in the normalised frame (inside [-0.5, 0.5]^3). Only the cell centres inside the
    mesh's bounding box are evaluated (the others are outside).
    """
    V = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    c = grid.cell_centres(resolution)
    occ = np.zeros((resolution,) * 3, dtype=bool)
    if len(F) == 0:
        return occ.ravel()
    lo, hi = V.min(0), V.max(0)
    idx = [np.nonzero((c >= lo[a]) & (c <= hi[a]))[0] for a in range(3)]
    if any(len(i) == 0 for i in idx):
        return occ.ravel()
    sub = np.stack(np.meshgrid(c[idx[0]], c[idx[1]], c[idx[2]], indexing="ij"), -1).reshape(-1, 3)
    w = winding_number(V, F, sub)
    occ[np.ix_(idx[0], idx[1], idx[2])] = (np.abs(w) > 0.5).reshape(len(idx[0]), len(idx[1]), len(idx[2]))
    return occ.ravel()


def candidate_cells(occupancy: np.ndarray, vertices: np.ndarray, faces: np.ndarray,
                    resolution: int = grid.RESOLUTION) -> np.ndarray:
    """Cells that may hold inside points: occupied cells and cells the surface may pass through.
    -> int (K, 3) cell indices. Used to propose volume samples far more often inside than the box."""
    mark = np.asarray(occupancy, dtype=bool).reshape((resolution,) * 3) | surface_cells(vertices, faces, resolution)
    return np.argwhere(mark)
