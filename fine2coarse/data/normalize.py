"""normalize.py
------------
Cleaning messy meshes and normalising every shape the way the paper's (axis-aligned) collections are.

Normalisation (applied to every prepared shape)::

    normalised = R_up (original - center) / scale

- R_up turns the input's up axis into +y: the identity for ``up="y"``; for ``up="z"`` the rotation
  (x, y, z) -> (x, z, -y), so a z-up mesh stands on its feet in the y-up frame.
- center is the centre of the axis-aligned bounding box (in the input frame) and scale the length of
  its diagonal, so the normalised shape has a unit bounding-box diagonal centred at the origin and
  lies inside [-0.5, 0.5]^3 (the evaluation grid of grid.py). No rotation other than R_up is
  applied: collections stay axis-aligned, as the paper's.

With ``up="y"`` this is exactly ``normalised = (original - center) / scale`` (the dataset contract).

Cleaning (`clean_mesh`) keeps the per-face labels aligned with the faces it keeps: drops faces
with out-of-range indices, merges duplicated vertices, drops degenerate (zero-area) and duplicated
faces, and makes the winding consistent per connected piece with outward normals where a piece is
closed.
"""

from __future__ import annotations

import numpy as np

UP_ROTATIONS = {
    "y": np.eye(3),
    "z": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]),  # z-up -> y-up
}


def up_rotation(up: str) -> np.ndarray:
    if up not in UP_ROTATIONS:
        raise ValueError(f"up axis {up!r}: expected one of {sorted(UP_ROTATIONS)}")
    return UP_ROTATIONS[up].copy()


def normalization(vertices: np.ndarray, up: str = "y") -> tuple[np.ndarray, float, np.ndarray]:
    """(center (3,), scale, R_up (3, 3)) of the normalisation above, from vertices (V, 3)."""
    V = np.asarray(vertices, dtype=np.float64)
    lo, hi = V.min(0), V.max(0)
    center = (lo + hi) / 2
    scale = float(np.linalg.norm(hi - lo))
    if not np.isfinite(scale) or scale <= 0:
        raise ValueError(f"cannot normalise: the bounding box has diagonal {scale}")
    return center, scale, up_rotation(up)


def apply_normalization(points: np.ndarray, center, scale, R=None) -> np.ndarray:
    """normalised = R (points - center) / scale. (N, 3) -> (N, 3)."""
    R = np.eye(3) if R is None else np.asarray(R)
    return (np.asarray(points, dtype=np.float64) - center) @ R.T / scale


def invert_normalization(points: np.ndarray, center, scale, R=None) -> np.ndarray:
    """original = R^T normalised * scale + center. (N, 3) -> (N, 3)."""
    R = np.eye(3) if R is None else np.asarray(R)
    return np.asarray(points, dtype=np.float64) * scale @ R + center


def normalize_vertices(vertices: np.ndarray, up: str = "y"):
    """-> (normalised vertices (V, 3), center, scale, R_up)."""
    center, scale, R = normalization(vertices, up)
    return apply_normalization(vertices, center, scale, R), center, scale, R


# -------------------------------------------------------------------------------------------------
def clean_mesh(vertices: np.ndarray, faces: np.ndarray, labels: np.ndarray | None = None, area_eps: float = 1e-12):
    """-> (vertices (V', 3), faces (F', 3), labels (F',) or None) of a cleaned mesh.

    area_eps is relative to the squared bounding-box diagonal.
    """
    import trimesh

    V = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    keep = np.all((F >= 0) & (F < len(V)), axis=1)
    F = F[keep]
    lab = None if labels is None else np.asarray(labels)[keep]
    diag = float(np.linalg.norm(V.max(0) - V.min(0))) if len(V) else 0.0
    # merge vertices that coincide up to 1e-9 of the diagonal
    q = np.round(V / max(diag, 1e-300) * 1e9).astype(np.int64)
    _, first, inverse = np.unique(q, axis=0, return_index=True, return_inverse=True)
    V, F = V[first], inverse.reshape(-1)[F]
    # degenerate faces: repeated vertices or (relative) zero area
    cross = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    area2 = np.linalg.norm(cross, axis=1)
    keep = (F[:, 0] != F[:, 1]) & (F[:, 1] != F[:, 2]) & (F[:, 0] != F[:, 2]) & (area2 > area_eps * diag**2)
    F = F[keep]
    lab = None if lab is None else lab[keep]
    # duplicated faces (the same three vertices in any order, either winding): keep the first
    _, first = np.unique(np.sort(F, axis=1), axis=0, return_index=True)
    first = np.sort(first)
    F = F[first]
    lab = None if lab is None else lab[first]
    # drop unreferenced vertices
    used = np.unique(F)
    remap = np.full(len(V), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    V, F = V[used], remap[F]
    if len(F):
        mesh = trimesh.Trimesh(V, F, process=False)
        mesh.faces = consistent_winding(mesh)  # consistent winding inside each connected piece (keeps face order)
        trimesh.repair.fix_inversion(mesh, multibody=True)  # closed pieces with negative volume are flipped
        F = np.asarray(mesh.faces, dtype=np.int64)
    return V, F, lab



def _same_direction(F: np.ndarray, pairs: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Per face pair (P, 2) sharing the edge (P, 2): whether both faces run along it in the same direction
    (an inconsistent winding). -> bool (P,)"""
    def forward(f):  # face f has the directed edge u -> v
        T = F[f]
        return np.any((T == edges[:, :1]) & (np.roll(T, -1, axis=1) == edges[:, 1:]), axis=1)

    return forward(pairs[:, 0]) == forward(pairs[:, 1])


def consistent_winding(mesh) -> np.ndarray:
    """The faces of a trimesh.Trimesh with the winding made consistent inside each connected piece: the faces
    `trimesh.repair.fix_winding` leaves (the same walk, so the same faces even on a piece that cannot be wound
    consistently), without its numpy calls per face pair (20-100k faces: 2-30 s there, 0.1-0.5 s here).

    The walk (trimesh's, through networkx 3): faces are the nodes of the graph of `mesh.face_adjacency` (faces
    across edges shared by exactly two faces) in the order first seen there, neighbours in the order added;
    each connected piece starts at networkx's first node of its subgraph and is walked breadth first; a face
    reached from its parent is flipped when both run along their shared edge in the same direction.
    -> (F, 3) int64"""
    F = np.asarray(mesh.faces, dtype=np.int64)
    pairs = np.asarray(mesh.face_adjacency, dtype=np.int64).reshape(-1, 2)
    edges = np.asarray(mesh.face_adjacency_edges, dtype=np.int64).reshape(-1, 2)
    same = _same_direction(F, pairs, edges) if len(pairs) else np.zeros(0, dtype=bool)
    if not same.any():
        return F.copy()  # already consistent: fix_winding returns at once
    adj: dict = {}  # networkx's adjacency of nx.from_edgelist(pairs): insertion-ordered dicts
    for u, v, e in zip(pairs[:, 0].tolist(), pairs[:, 1].tolist(), same.tolist()):
        if u not in adj:
            adj[u] = {}
        if v not in adj:
            adj[v] = {}
        adj[u][v] = e
        adj[v][u] = e
    flip = np.zeros(len(F), dtype=bool)
    seen: set = set()
    for v in adj:  # nx.connected_components
        if v in seen:
            continue
        piece = {v}  # nx's _plain_bfs: the same set, built in the same order
        level = [v]
        while level:
            nxt = []
            for a in level:
                for b in adj[a]:
                    if b not in piece:
                        piece.add(b)
                        nxt.append(b)
            level = nxt
        seen.update(piece)
        # next(iter(subgraph.nodes())): networkx iterates the set it built from the piece (one node at a time,
        # nbunch_iter) when the piece holds fewer than half the graph's nodes, else the graph's nodes (v first)
        start = next(iter({b for b in piece})) if 2 * len(piece) < len(adj) else v
        reached = {start}
        level = [start]
        while level:  # nx.bfs_edges: flip[child] = flip[parent] xor (same direction on their shared edge)
            nxt = []
            for a in level:
                fa = flip[a]
                for b, e in adj[a].items():
                    if b not in reached:
                        reached.add(b)
                        flip[b] = fa ^ e
                        nxt.append(b)
            level = nxt
    out = F.copy()
    out[flip] = out[flip][:, ::-1]
    return out
