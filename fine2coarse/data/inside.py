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


def surface_cells(vertices: np.ndarray, faces: np.ndarray, resolution: int = grid.RESOLUTION) -> np.ndarray:
    """Bool (res, res, res): cells whose box meets the bounding box of some triangle (a superset of the
    cells the surface passes through). Cells outside this set hold no surface."""
    V = np.asarray(vertices, dtype=np.float64)
    T = V[np.asarray(faces, dtype=np.int64)]  # (F, 3, 3)
    step = 2 * grid.EXTENT / resolution
    lo = np.clip(np.floor((T.min(1) + grid.EXTENT) / step - 1e-6).astype(np.int64), 0, resolution - 1)
    hi = np.clip(np.floor((T.max(1) + grid.EXTENT) / step + 1e-6).astype(np.int64), 0, resolution - 1)
    mark = np.zeros((resolution,) * 3, dtype=bool)
    for (a, b, c), (d, e, f) in zip(lo, hi):
        mark[a : d + 1, b : e + 1, c : f + 1] = True
    return mark


def occupancy_grid(vertices: np.ndarray, faces: np.ndarray, resolution: int = grid.RESOLUTION,
                   block: int = 8, exact: bool = False) -> np.ndarray:
    """Occupancy of the evaluation grid's cell centres (grid.grid_points, 'ij' order). -> bool (res^3,).

    The mesh must be in the normalised frame (inside [-0.5, 0.5]^3).

    The winding number is evaluated at every cell centre of the blocks (block^3 cells) that the surface
    may pass through (`surface_cells`). Away from the surface w is smooth, and for a closed surface
    constant: a block without surface takes its value from its 8 corner cells and its centre when
    they agree (else all its cells are evaluated). This is exact for closed meshes and, on open
    meshes, only differs where the w = 1/2 "soap film" across a hole cuts a block without touching
    any of those 9 points. `exact=True` evaluates every cell centre in the bounding box instead.
    """
    V = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    c = grid.cell_centres(resolution)
    occ = np.zeros((resolution,) * 3, dtype=bool)
    if len(F) == 0:
        return occ.ravel()
    if exact or resolution % block:
        lo, hi = V.min(0), V.max(0)
        idx = [np.nonzero((c >= lo[a]) & (c <= hi[a]))[0] for a in range(3)]
        if any(len(i) == 0 for i in idx):
            return occ.ravel()
        sub = np.stack(np.meshgrid(c[idx[0]], c[idx[1]], c[idx[2]], indexing="ij"), -1).reshape(-1, 3)
        w = winding_number(V, F, sub)
        occ[np.ix_(idx[0], idx[1], idx[2])] = (np.abs(w) > 0.5).reshape(len(idx[0]), len(idx[1]), len(idx[2]))
        return occ.ravel()
    nb = resolution // block
    surf = surface_cells(V, F, resolution)
    has_surface = surf.reshape(nb, block, nb, block, nb, block).any(axis=(1, 3, 5))  # (nb, nb, nb)
    # probes of the surface-free blocks: 8 corner cells and the centre cell
    free = np.argwhere(~has_surface)  # (K, 3) block indices
    offs = np.array([[(k >> i) & 1 for i in range(3)] for k in range(8)]) * (block - 1)
    offs = np.concatenate([offs, np.full((1, 3), block // 2)])  # (9, 3)
    probe_cells = free[:, None, :] * block + offs[None]  # (K, 9, 3)
    w = winding_number(V, F, c[probe_cells].reshape(-1, 3)).reshape(len(free), 9)
    inside_probe = np.abs(w) > 0.5
    agree = inside_probe.all(1) | (~inside_probe).all(1)
    for (i, j, k), val in zip(free[agree], inside_probe[agree, 0]):
        if val:
            occ[i * block : (i + 1) * block, j * block : (j + 1) * block, k * block : (k + 1) * block] = True
    # full evaluation of the blocks with surface and of the free blocks whose probes disagree
    full = np.concatenate([np.argwhere(has_surface), free[~agree]])
    if len(full):
        local = np.stack(np.meshgrid(*(np.arange(block),) * 3, indexing="ij"), -1).reshape(-1, 3)
        cells = (full[:, None, :] * block + local[None]).reshape(-1, 3)  # (K * block^3, 3)
        w = winding_number(V, F, c[cells])
        occ[cells[:, 0], cells[:, 1], cells[:, 2]] = np.abs(w) > 0.5
    return occ.ravel()


def candidate_cells(occupancy: np.ndarray, vertices: np.ndarray, faces: np.ndarray,
                    resolution: int = grid.RESOLUTION) -> np.ndarray:
    """Cells that may hold inside points: occupied cells and cells the surface may pass through.
    -> int (K, 3) cell indices. Used to propose volume samples far more often inside than the box."""
    mark = np.asarray(occupancy, dtype=bool).reshape((resolution,) * 3) | surface_cells(vertices, faces, resolution)
    return np.argwhere(mark)
