"""A reference abstraction from known parts: one oriented bounding box per part instance.

When a shape's parts are annotated (the procedural collections label every face), the cuboid set that
"follows the parts" can be built without a network: split every part label into its connected pieces
(the four legs of a chair carry one label 'leg' but are four pieces) and fit each piece's oriented
bounding box (`geometry.oriented_bounding_box`). The downstream tasks on this set show what a perfect
part-consistent abstraction would give, and tests use it as a known answer.

    >>> points, labels, pieces, cuboids = mesh_part_cuboids(vertices, faces, face_labels)   # doctest: +SKIP
    >>> cuboids = cuboids.reindexed(rank_index(cuboids, piece_names, part_names))            # doctest: +SKIP

`rank_index` gives the boxes a collection-consistent global index, as a consistent abstraction would:
label * 8 + the rank of the box among the boxes of its label (ordered by centre x, then z).
"""

from __future__ import annotations

import numpy as np
import torch
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from fine2coarse import geometry
from fine2coarse.cuboids import CuboidSet
from fine2coarse.data.normalize import normalize_vertices


def label_pieces(faces: np.ndarray, face_labels: np.ndarray) -> np.ndarray:
    """Connected pieces of each part label. faces (F, 3), face_labels (F,) -> (F,) piece id per face (-1 for
    faces with label -1). Two faces are in one piece when they share an edge and carry the same label;
    piece ids are numbered by label, then by the smallest face of the piece."""
    import trimesh

    faces = np.asarray(faces, dtype=np.int64)
    face_labels = np.asarray(face_labels).reshape(-1)
    if len(face_labels) != len(faces):
        raise ValueError(f"label_pieces: {len(face_labels)} face labels for {len(faces)} faces")
    adj = trimesh.graph.face_adjacency(faces)  # (E, 2) faces sharing an edge
    same = face_labels[adj[:, 0]] == face_labels[adj[:, 1]]
    adj = adj[same]
    F = len(faces)
    graph = coo_matrix((np.ones(len(adj)), (adj[:, 0], adj[:, 1])), shape=(F, F))
    _, comp = connected_components(graph, directed=False)
    pieces = np.full(F, -1, dtype=np.int64)
    order = sorted({(int(face_labels[f]), int(comp[f])) for f in range(F) if face_labels[f] >= 0},
                   key=lambda lc: (lc[0], np.flatnonzero(comp == lc[1])[0]))
    for pid, (_, c) in enumerate(order):
        pieces[comp == c] = pid
    return pieces


def part_cuboids(points: np.ndarray, pieces: np.ndarray, min_points: int = 8, source: str = "") -> CuboidSet:
    """One oriented bounding box per piece id >= 0 with at least `min_points` points; index = piece id."""
    points = np.asarray(points, dtype=np.float64)
    pieces = np.asarray(pieces).reshape(-1)
    ids = [int(p) for p in np.unique(pieces) if p >= 0 and np.sum(pieces == p) >= min_points]
    if not ids:
        raise ValueError(f"part_cuboids: no piece of {source or 'this shape'!r} has {min_points} or more points")
    r, t, s = [], [], []
    for p in ids:
        q, c, h = geometry.oriented_bounding_box(torch.as_tensor(points[pieces == p])[None])
        r.append(q[0].numpy())
        t.append(c[0].numpy())
        s.append(np.maximum(h[0].numpy(), 1e-4))
    return CuboidSet.from_boxes(np.array(t), np.array(s), np.array(r), index=np.array(ids), source=source)


def mesh_part_cuboids(vertices, faces, face_labels, num_points: int = 8192, seed: int = 0, normalize: bool = True,
                      source: str = ""):
    """Sample a labelled mesh and fit a box to every part piece.

    -> (points (P, 3), labels (P,) part ids, pieces (P,) piece ids, CuboidSet), in the dataset frame
    (unit bounding-box diagonal) when `normalize`.
    """
    import trimesh

    v = np.asarray(vertices, dtype=np.float64)
    if normalize:
        v, center, scale, _ = normalize_vertices(v)  # the dataset frame (data/normalize.py), +y up as given
    face_labels = np.asarray(face_labels).reshape(-1)
    mesh = trimesh.Trimesh(v, np.asarray(faces), process=False)
    points, face_idx = trimesh.sample.sample_surface(mesh, num_points, seed=seed)
    pieces_f = label_pieces(mesh.faces, face_labels)
    cub = part_cuboids(points, pieces_f[face_idx], source=source)
    if normalize:
        cub.center, cub.scale = center, scale
    return np.asarray(points), face_labels[face_idx].astype(np.int64), pieces_f[face_idx], cub


def rank_index(cuboids: CuboidSet, piece_names, part_names, per_label: int = 8) -> np.ndarray:
    """A collection-consistent global index for part boxes: label * per_label + rank of the box among the
    boxes of its label, ordered by centre x, then z (ranks beyond per_label - 1 share the last slot).

    piece_names: the part name of every cuboid; part_names: the category's parts in label order."""
    index = np.zeros(len(cuboids), dtype=np.int64)
    for lbl, name in enumerate(part_names):
        members = [m for m in range(len(cuboids)) if piece_names[m] == name]
        t = cuboids.translation
        members.sort(key=lambda m: (round(float(t[m, 0]), 3), round(float(t[m, 2]), 3)))
        for rank, m in enumerate(members):
            index[m] = lbl * per_label + min(rank, per_label - 1)
    return index


def piece_names(labels: np.ndarray, pieces: np.ndarray, cuboids: CuboidSet, part_names) -> list[str]:
    """The part name of every cuboid made by `part_cuboids` (its index is the piece id)."""
    labels, pieces = np.asarray(labels), np.asarray(pieces)
    return [str(part_names[int(labels[pieces == p][0])]) for p in cuboids.index]
