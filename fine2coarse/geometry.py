"""Cuboids as batched, differentiable tensors.

Convention (used everywhere in fine2coarse)
-------------------------------------------
A cuboid is a unit quaternion ``rotation`` q = (w, x, y, z), a ``translation`` t (its centre) and a
``half_size`` s (half extents, all > 0):

    world = R(q) @ local + t          local = R(q)^T @ (world - t)

so the columns of R(q) are the cuboid's axes in world coordinates. Batched shapes: rotation (B, M, 4),
translation (B, M, 3), half_size (B, M, 3). Letters: B batch, N points, M cuboids, J samples per cuboid.

Corners and faces, in the local frame (corner k has bit i of k set where its axis-i coordinate is +s_i)::

            6 ----------- 7              corner k = ((k>>0)&1, (k>>1)&1, (k>>2)&1) -> -s or +s
           /|            /|               0 (-,-,-)  1 (+,-,-)  2 (-,+,-)  3 (+,+,-)
          / |           / |               4 (-,-,+)  5 (+,-,+)  6 (-,+,+)  7 (+,+,+)
         4 ----------- 5  |
         |  2 ---------|- 3     z        face f: axis f // 2, side -1 (f even) or +1 (f odd)
         | /           | /      |  y      0: -x  1: +x  2: -y  3: +y  4: -z  5: +z
         |/            |/       | /
         0 ----------- 1        |/___ x   each face = 2 triangles wound counter-clockwise seen
                                           from outside (outward normals): 12 triangles in all.

Distances are exact and unsquared. Everything here is differentiable with respect to rotation,
translation and half_size.

Checked entries: `point_cuboid_distance`, `sample_surface` and `sample_volume` check their arguments
(tensors or numpy arrays of floats, the shapes above with one B and one M, finite values, half sizes > 0,
non-zero quaternions) and raise ValueError naming the argument, its shape and the expected one. The
training loop calls `_point_cuboid_distance`, `_sample_surface` and `_sample_volume`, the same code without
the checks (a check reads the values back from the device once per call).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

EPS = 1e-8

# -------------------------------------------------------------------------------------------------
# Corner and face tables (built once; see the diagram above).
CORNER_SIGNS = torch.tensor([[(k >> i) & 1 for i in range(3)] for k in range(8)], dtype=torch.float64) * 2 - 1


def _face_tables() -> tuple[np.ndarray, np.ndarray]:
    quads = []
    for f in range(6):
        axis, side = f // 2, (1 if f % 2 else -1)
        u, v = (axis + 1) % 3, (axis + 2) % 3  # u x v = +axis (cyclic order)
        cycle = [(-1, -1), (1, -1), (1, 1), (-1, 1)]  # counter-clockwise seen from +axis
        if side < 0:
            cycle = cycle[::-1]
        quad = []
        for cu, cv in cycle:
            bits = [0, 0, 0]
            bits[axis] = 1 if side > 0 else 0
            bits[u] = 1 if cu > 0 else 0
            bits[v] = 1 if cv > 0 else 0
            quad.append(bits[0] + 2 * bits[1] + 4 * bits[2])
        quads.append(quad)
    quads = np.array(quads)
    triangles = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]], axis=0)
    triangles = triangles[np.argsort(np.r_[np.arange(6), np.arange(6)], kind="stable")]
    return quads, triangles


FACE_QUADS, FACE_TRIANGLES = _face_tables()  # (6, 4) corner indices; (12, 3), triangles 2f and 2f+1 on face f


# -------------------------------------------------------------------------------------------------
# Argument checks of the public entries
def _tensor(x, name: str, fn: str) -> Tensor:
    if isinstance(x, np.ndarray):
        x = torch.from_numpy(x)
    if not isinstance(x, Tensor):
        raise ValueError(f"{fn}: {name} is a {type(x).__name__}, expected a torch tensor or a numpy array")
    if not x.is_floating_point():
        raise ValueError(f"{fn}: {name} has dtype {x.dtype}, expected floating point")
    return x


def _check_shape(x: Tensor, name: str, fn: str, expected: tuple, dims: dict) -> None:
    """x.shape against `expected` (ints or letters); letters bind in `dims` (one B, one M, ...)."""
    want = "(" + ", ".join(str(e) for e in expected) + ")"
    ok = x.ndim == len(expected)
    if ok:
        for e, n in zip(expected, x.shape):
            if isinstance(e, int):
                ok = ok and n == e
            elif dims.setdefault(e, n) != n:
                ok = False
    if not ok:
        bound = ", ".join(f"{k}={v}" for k, v in dims.items() if k in expected)
        raise ValueError(f"{fn}: {name} has shape {tuple(x.shape)}, expected {want}"
                         + (f" with {bound}" if bound else ""))


def _check_finite(x: Tensor, name: str, fn: str) -> None:
    if not bool(torch.isfinite(x).all()):
        raise ValueError(f"{fn}: {name} holds NaN or infinite values")


def check_cuboids(rotation, translation, half_size, fn: str, dims: dict | None = None):
    """The cuboid arguments as tensors, checked: rotation (B, M, 4) non-zero, translation (B, M, 3),
    half_size (B, M, 3) > 0, all finite. -> (rotation, translation, half_size)."""
    dims = {} if dims is None else dims
    r, t, s = (_tensor(v, n, fn)
               for v, n in ((rotation, "rotation"), (translation, "translation"), (half_size, "half_size")))
    _check_shape(r, "rotation", fn, ("B", "M", 4), dims)
    _check_shape(t, "translation", fn, ("B", "M", 3), dims)
    _check_shape(s, "half_size", fn, ("B", "M", 3), dims)
    for v, n in ((r, "rotation"), (t, "translation"), (s, "half_size")):
        _check_finite(v, n, fn)
    if bool((s <= 0).any()):
        raise ValueError(f"{fn}: half_size has values <= 0 (smallest {float(s.min()):.3g}); expected half extents > 0")
    if bool((r.norm(dim=-1) <= EPS).any()):
        raise ValueError(f"{fn}: rotation holds a zero quaternion; expected non-zero (w, x, y, z)")
    return r, t, s


def _check_count(J, fn: str) -> None:
    if isinstance(J, bool) or not isinstance(J, (int, np.integer)) or J < 1:
        raise ValueError(f"{fn}: J = {J!r}, expected a whole number of samples per cuboid >= 1")


# -------------------------------------------------------------------------------------------------
# Quaternions and rotations
def normalize_quaternion(q: Tensor, eps: float = EPS) -> Tensor:
    """q / max(|q|, eps) along the last axis. (..., 4) -> (..., 4)."""
    return q / q.norm(dim=-1, keepdim=True).clamp_min(eps)


def quaternion_to_matrix(q: Tensor) -> Tensor:
    """Rotation matrices of quaternions (w, x, y, z), normalised first. (..., 4) -> (..., 3, 3)."""
    w, x, y, z = normalize_quaternion(q).unbind(-1)
    row0 = torch.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1)
    row1 = torch.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1)
    row2 = torch.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)
    return torch.stack([row0, row1, row2], -2)


def matrix_to_quaternion(R: Tensor) -> Tensor:
    """Unit quaternion (w, x, y, z) with w >= 0 of rotation matrices. (..., 3, 3) -> (..., 4).

    Shepperd's method: the largest of 4w^2, 4x^2, 4y^2, 4z^2 picks the numerically safe branch.
    """
    m = R
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    trace = m00 + m11 + m22
    cands = torch.stack(
        [
            torch.stack([1 + trace, m[..., 2, 1] - m[..., 1, 2],
                         m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]], -1),
            torch.stack([m[..., 2, 1] - m[..., 1, 2], 1 + m00 - m11 - m22,
                         m[..., 0, 1] + m[..., 1, 0], m[..., 0, 2] + m[..., 2, 0]], -1),
            torch.stack([m[..., 0, 2] - m[..., 2, 0], m[..., 0, 1] + m[..., 1, 0],
                         1 - m00 + m11 - m22, m[..., 1, 2] + m[..., 2, 1]], -1),
            torch.stack([m[..., 1, 0] - m[..., 0, 1], m[..., 0, 2] + m[..., 2, 0],
                         m[..., 1, 2] + m[..., 2, 1], 1 - m00 - m11 + m22], -1),
        ],
        -2,
    )  # (..., 4 branches, 4)
    diag = torch.stack([1 + trace, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22], -1)
    best = diag.argmax(-1)
    q = torch.gather(cands, -2, best[..., None, None].expand(*best.shape, 1, 4)).squeeze(-2)
    q = normalize_quaternion(q)
    return torch.where(q[..., :1] < 0, -q, q)


def to_local(points: Tensor, rotation: Tensor, translation: Tensor) -> Tensor:
    """Points in every cuboid's frame: R^T (x - t). points (B, N, 3) -> (B, N, M, 3)."""
    R = quaternion_to_matrix(rotation)  # (B, M, 3, 3)
    d = points[:, :, None, :] - translation[:, None, :, :]  # (B, N, M, 3)
    return torch.einsum("bmji,bnmj->bnmi", R, d)


def to_world(local: Tensor, rotation: Tensor, translation: Tensor) -> Tensor:
    """Cuboid-frame points to world: R p + t. local (B, M, J, 3) -> (B, M, J, 3)."""
    R = quaternion_to_matrix(rotation)  # (B, M, 3, 3)
    return torch.einsum("bmij,bmkj->bmki", R, local) + translation[:, :, None, :]


# -------------------------------------------------------------------------------------------------
# Corners, meshes, area, volume
def corners(rotation: Tensor, translation: Tensor, half_size: Tensor) -> Tensor:
    """The 8 corners in the order of the diagram. -> (B, M, 8, 3)."""
    signs = CORNER_SIGNS.to(half_size)  # (8, 3)
    local = signs[None, None] * half_size[:, :, None, :]  # (B, M, 8, 3)
    return to_world(local, rotation, translation)


def surface_area(half_size: Tensor) -> Tensor:
    """8 (s_x s_y + s_y s_z + s_z s_x). (..., 3) -> (...)."""
    sx, sy, sz = half_size.unbind(-1)
    return 8 * (sx * sy + sy * sz + sz * sx)


def volume(half_size: Tensor) -> Tensor:
    """8 s_x s_y s_z. (..., 3) -> (...)."""
    return 8 * half_size.prod(-1)


def face_areas(half_size: Tensor) -> Tensor:
    """Area of faces 0..5 (-x, +x, -y, +y, -z, +z). (..., 3) -> (..., 6)."""
    sx, sy, sz = half_size.unbind(-1)
    per_axis = torch.stack([4 * sy * sz, 4 * sz * sx, 4 * sx * sy], -1)  # face normal to x, y, z
    return per_axis.repeat_interleave(2, dim=-1)


# -------------------------------------------------------------------------------------------------
# Sampling
def _local_face_points(face: Tensor, uv: Tensor) -> Tensor:
    """Points on the unit cube [-1, 1]^3: face ids (...,) and uv in [-1, 1]^2 (..., 2) -> (..., 3)."""
    axis = face // 2
    side = (face % 2).to(uv.dtype) * 2 - 1
    out = torch.zeros(*face.shape, 3, dtype=uv.dtype, device=uv.device)
    u_axis = (axis + 1) % 3
    v_axis = (axis + 2) % 3
    out.scatter_(-1, axis[..., None], side[..., None])
    out.scatter_(-1, u_axis[..., None], uv[..., :1])
    out.scatter_(-1, v_axis[..., None], uv[..., 1:])
    return out


def sample_surface(
    rotation: Tensor,
    translation: Tensor,
    half_size: Tensor,
    J: int,
    generator: torch.Generator | None = None,
    return_faces: bool = False,
):
    """J points per cuboid, uniform over its surface. -> (B, M, J, 3) (and face ids (B, M, J)).

    Checks its arguments (see the module docstring); `_sample_surface` is the same without checks.
    """
    _check_count(J, "sample_surface")
    r, t, s = check_cuboids(rotation, translation, half_size, "sample_surface")
    return _sample_surface(r, t, s, int(J), generator, return_faces)


def _sample_surface(
    rotation: Tensor,
    translation: Tensor,
    half_size: Tensor,
    J: int,
    generator: torch.Generator | None = None,
    return_faces: bool = False,
):
    """sample_surface without argument checks (the training loop).

    Faces are chosen in proportion to their area by stratified inverse-CDF sampling: sample j takes
    u_j = (j + U[0, 1)) / J and the face whose area-CDF interval holds u_j, so each face gets its
    area share of the J samples to within two samples (one partial stratum at each end of its interval).
    Within a face, the point is uniform. The point is s * unit_point rotated and translated (reparameterised):
    gradients reach rotation, translation and half_size. The choice of face is piecewise constant in the sizes
    and carries no gradient.
    """
    B, M, _ = half_size.shape
    dev, dt = half_size.device, half_size.dtype
    areas = face_areas(half_size.detach())  # (B, M, 6)
    cdf = torch.cumsum(areas, -1)
    cdf = cdf / cdf[..., -1:].clamp_min(EPS)
    u = (torch.arange(J, device=dev, dtype=dt) + torch.rand(B, M, J, device=dev, dtype=dt, generator=generator)) / J
    face = torch.searchsorted(cdf.contiguous(), u.contiguous(), right=True).clamp_max(5)  # (B, M, J)
    uv = torch.rand(B, M, J, 2, device=dev, dtype=dt, generator=generator) * 2 - 1
    unit = _local_face_points(face, uv)  # (B, M, J, 3) on [-1, 1]^3
    points = to_world(unit * half_size[:, :, None, :], rotation, translation)
    return (points, face) if return_faces else points


def sample_volume(
    rotation: Tensor, translation: Tensor, half_size: Tensor, J: int, generator: torch.Generator | None = None
) -> Tensor:
    """J points per cuboid, uniform inside: s * U[-1, 1]^3 in the local frame. -> (B, M, J, 3).

    Checks its arguments (see the module docstring); `_sample_volume` is the same without checks.
    """
    _check_count(J, "sample_volume")
    r, t, s = check_cuboids(rotation, translation, half_size, "sample_volume")
    return _sample_volume(r, t, s, int(J), generator)


def _sample_volume(
    rotation: Tensor, translation: Tensor, half_size: Tensor, J: int, generator: torch.Generator | None = None
) -> Tensor:
    """sample_volume without argument checks (the training loop)."""
    B, M, _ = half_size.shape
    u = torch.rand(B, M, J, 3, device=half_size.device, dtype=half_size.dtype, generator=generator) * 2 - 1
    return to_world(u * half_size[:, :, None, :], rotation, translation)


# -------------------------------------------------------------------------------------------------
# Distances and inside tests
def _safe_norm(v: Tensor) -> Tensor:
    """Euclidean norm over the last axis with a zero (not NaN) gradient at v = 0."""
    sq = (v * v).sum(-1)
    return torch.where(sq > 0, sq.clamp_min(1e-30).sqrt(), torch.zeros_like(sq))


def point_cuboid_distance(
    points: Tensor, rotation: Tensor, translation: Tensor, half_size: Tensor, solid: bool = False
) -> Tensor:
    """Exact Euclidean distance of every point to every cuboid. points (B, N, 3) -> (B, N, M).

    Checks its arguments (see the module docstring); `_point_cuboid_distance` is the same without checks.
    """
    fn, dims = "point_cuboid_distance", {}
    p = _tensor(points, "points", fn)
    _check_shape(p, "points", fn, ("B", "N", 3), dims)
    _check_finite(p, "points", fn)
    r, t, s = check_cuboids(rotation, translation, half_size, fn, dims)
    return _point_cuboid_distance(p, r.to(p.dtype), t.to(p.dtype), s.to(p.dtype), solid)


def _point_cuboid_distance(
    points: Tensor, rotation: Tensor, translation: Tensor, half_size: Tensor, solid: bool = False
) -> Tensor:
    """point_cuboid_distance without argument checks (the training loop).

    With q = |local| - s (per axis):
      solid=True:  || max(q, 0) ||                      (0 inside the solid cuboid)
      solid=False: || max(q, 0) || + max(-max_i q_i, 0)   (distance to the surface, also from inside)
    Memory O(B N M) (the local coordinates); no samples.
    """
    q = to_local(points, rotation, translation).abs() - half_size[:, None, :, :]  # (B, N, M, 3)
    outside = _safe_norm(q.clamp_min(0))
    if solid:
        return outside
    inside = (-q.max(-1).values).clamp_min(0)
    return outside + inside


def points_inside(points: Tensor, rotation: Tensor, translation: Tensor, half_size: Tensor) -> Tensor:
    """Whether each point lies in each (closed) cuboid. points (B, N, 3) -> (B, N, M) bool."""
    local = to_local(points, rotation, translation)
    return (local.abs() <= half_size[:, None, :, :]).all(-1)


# -------------------------------------------------------------------------------------------------
# Oriented bounding boxes
def _box_in_frames(points: Tensor, frames: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """Axis-aligned box of `points` in each candidate frame.

    points (B, P, 3), frames (B, C, 3, 3) with columns = axes. -> centre (B, C, 3) world, half (B, C, 3), volume (B, C).
    """
    local = torch.einsum("bcji,bpj->bcpi", frames, points)  # (B, C, P, 3)
    lo, hi = local.min(2).values, local.max(2).values
    half = (hi - lo) / 2
    centre = torch.einsum("bcij,bcj->bci", frames, (hi + lo) / 2)
    return centre, half, volume(half)


def _pca_frames(points: Tensor) -> Tensor:
    """Right-handed principal axes of each point set. (B, P, 3) -> (B, 3, 3)."""
    centred = points - points.mean(1, keepdim=True)
    cov = centred.transpose(1, 2) @ centred / max(points.shape[1], 1)
    _, vecs = torch.linalg.eigh(cov.double())
    return _fix_handedness(vecs.to(points.dtype))


def _fix_handedness(frames: Tensor) -> Tensor:
    det = torch.linalg.det(frames)
    flip = torch.where(det < 0, -torch.ones_like(det), torch.ones_like(det))
    return torch.cat([frames[..., :2], frames[..., 2:] * flip[..., None, None]], -1)


def check_points(points, name: str = "points", batched: bool | None = None) -> None:
    """ValueError unless `points` is a non-empty array of finite coordinates of shape (P, 3) (batched False),
    (B, P, 3) (True) or either (None)."""
    shape = tuple(points.shape)
    ndims = {None: (2, 3), False: (2,), True: (3,)}[batched]
    want = {None: "(P, 3) or (B, P, 3)", False: "(P, 3)", True: "(B, P, 3)"}[batched]
    if len(shape) not in ndims or shape[-1] != 3:
        raise ValueError(f"{name}: shape {shape}, expected {want}")
    if 0 in shape:
        raise ValueError(f"{name}: shape {shape} is empty, expected at least one point")
    finite = torch.isfinite(points).all() if isinstance(points, Tensor) else np.isfinite(points).all()
    if not bool(finite):
        raise ValueError(f"{name}: holds NaN or infinite coordinates, expected finite numbers")


def check_cuboid_arrays(rotation, translation, half_size, name: str = "cuboids") -> None:
    """ValueError unless rotation (B, G, 4), translation (B, G, 3), half_size (B, G, 3) agree, G >= 1, and every
    value is finite."""
    r, t, s = (tuple(x.shape) for x in (rotation, translation, half_size))
    if len(s) != 3 or s[-1] != 3 or r != s[:2] + (4,) or t != s or 0 in s:
        raise ValueError(f"{name}: rotation {r}, translation {t}, half_size {s}; expected (B, G, 4), (B, G, 3), "
                         "(B, G, 3) with G >= 1")
    for what, x in (("rotation", rotation), ("translation", translation), ("half_size", half_size)):
        if not bool(torch.isfinite(torch.as_tensor(x)).all()):
            raise ValueError(f"{name}: {what} holds NaN or infinite values, expected finite numbers")


def oriented_bounding_box(points: Tensor, candidate_frames: Tensor | None = None):
    """Oriented bounding box of point sets. points (B, P, 3) -> (rotation (B, 4), translation (B, 3), half_size (B, 3)).

    Method (DECISION): the smallest-volume box among candidate frames, the PCA frame of the points and
    any `candidate_frames` (B, C, 3, 3) given. It is exact when the box's frame is among the candidates
    (as in `cuboids_bounding_box` for boxes that share a frame) or when the points are the corners of one
    box with distinct extents; otherwise it is an upper bound of the minimal-volume box (PCA of sampled
    points is noisy: a few percent larger for well-separated extents, much larger for near-cubes). Tests
    compare it with trimesh's `bounds.oriented_bounds` (minimal volume, from the convex hull).
    Vectorised, so it scores every pair of a merge round at once.
    """
    check_points(points, "oriented_bounding_box: points", batched=True)
    frames = _pca_frames(points)[:, None]  # (B, 1, 3, 3)
    if candidate_frames is not None:
        frames = torch.cat([frames, candidate_frames.to(points)], 1)
    centre, half, vol = _box_in_frames(points, frames)
    best = vol.argmin(1)
    idx = torch.arange(points.shape[0], device=points.device)
    return matrix_to_quaternion(frames[idx, best]), centre[idx, best], half[idx, best]


def cuboids_bounding_box(rotation: Tensor, translation: Tensor, half_size: Tensor):
    """Oriented bounding box of each group of cuboids (the union of their corners).

    rotation (B, G, 4), translation (B, G, 3), half_size (B, G, 3) -> (B, 4), (B, 3), (B, 3).
    Candidate frames: each cuboid's own frame and the PCA frame of all 8G corners.
    """
    B, G, _ = half_size.shape
    pts = corners(rotation, translation, half_size).reshape(B, G * 8, 3)
    return oriented_bounding_box(pts, quaternion_to_matrix(rotation))


def _hull_directions(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit face normals (F, 3) and unit edge directions (E, 3) of the convex hull of points (P, 3), deduplicated.

    Empty arrays when the points span no volume (qhull fails even when joggled)."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(points)
    except (QhullError, ValueError):
        try:
            hull = ConvexHull(points, qhull_options="QJ")
        except (QhullError, ValueError):
            return np.zeros((0, 3)), np.zeros((0, 3))
    P = len(points)
    edges = np.concatenate([hull.simplices[:, [0, 1]], hull.simplices[:, [1, 2]], hull.simplices[:, [2, 0]]])
    edges = np.sort(edges, 1)
    key = np.unique(edges[:, 0] * P + edges[:, 1])
    d = points[key % P] - points[key // P]
    d = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-300)
    return _unique_directions(hull.equations[:, :3]), _unique_directions(d)


def _unique_directions(v: np.ndarray) -> np.ndarray:
    """Unit vectors (K, 3) without repeats (v and -v count as one), to 1e-5, in their first order."""
    if len(v) == 0:
        return v
    v = np.where(v[:, :1] < 0, -v, v)
    q = np.round(v * 1e5).astype(np.int64) + 100_001
    _, keep = np.unique((q[:, 0] * 200_003 + q[:, 1]) * 200_003 + q[:, 2], return_index=True)
    return v[np.sort(keep)]


def _face_flush_boxes(points: Tensor) -> tuple[Tensor, Tensor]:
    """Candidate frames of a minimal box for each point set: one box face flush with a convex-hull face.

    points (B, P, 3) float64 -> frames (B, C, 3, 3) (columns = axes), valid (B, C) bool. For each hull face
    normal n the box's other two axes follow a hull edge projected onto the plane normal to n: the edges of
    the projected hull are projections of hull edges, and a minimal-area rectangle of a convex polygon has a
    side on one of its edges (Freeman & Shapira 1975), so these frames hold the best box with a face on n.
    """
    B = points.shape[0]
    dirs = [_hull_directions(p) for p in points.detach().cpu().numpy()]
    F = max([len(n) for n, _ in dirs] + [1])
    E = max([len(e) for _, e in dirs] + [1])
    n = torch.zeros(B, F, 3, dtype=torch.float64)
    e = torch.zeros(B, E, 3, dtype=torch.float64)
    has_n = torch.zeros(B, F, dtype=torch.bool)
    has_e = torch.zeros(B, E, dtype=torch.bool)
    for b, (nb, eb) in enumerate(dirs):
        n[b, :len(nb)] = torch.as_tensor(nb)
        e[b, :len(eb)] = torch.as_tensor(eb)
        has_n[b, :len(nb)] = True
        has_e[b, :len(eb)] = True
    n = n.to(points)
    e = e.to(points)
    # e1 = e projected onto the plane normal to n, normalised; e2 = n x e1.
    # v: (B, F, E, 3)
    v = e[:, None, :, :] - (e[:, None, :, :] * n[:, :, None, :]).sum(-1, keepdim=True) * n[:, :, None, :]
    length = v.norm(dim=-1)
    valid = has_n[:, :, None] & has_e[:, None, :] & (length > 1e-9)
    e1 = v / length.clamp_min(1e-12)[..., None]
    nn = n[:, :, None, :].expand_as(e1)
    e2 = torch.linalg.cross(nn, e1)
    frames = torch.stack([e1, e2, nn], -1)  # (B, F, E, 3, 3), columns e1, e2, n (right-handed)
    return frames.reshape(B, F * E, 3, 3), valid.reshape(B, F * E)


def minimal_bounding_box(points, candidate_frames=None):
    """The minimal-volume oriented bounding box of a point set (or of a batch of equally sized sets).

    points (P, 3) numpy / torch -> rotation (4,), translation (3,), half_size (3,) of the same kind;
    points (B, P, 3) -> (B, 4), (B, 3), (B, 3). candidate_frames (B, C, 3, 3) (columns = axes) are tried
    first (for cuboids: their own frames), so a box among them wins every tie.

    Method: the smallest box over (1) the candidate frames and the PCA frame and (2) every frame with one
    face flush with a face of the points' convex hull (scipy's qhull) and a side along a projected hull
    edge (_face_flush_boxes): the method of trimesh's `bounds.oriented_bounds`, vectorised, and
    tested against it (tests/test_geometry.py). The exact optimum (O'Rourke 1985) may instead have two
    adjacent faces each flush with a hull edge and no face on a hull face; such boxes are not searched,
    so in those rare cases the result is an upper bound of the minimum. For two equal cuboids twisted by
    45 degrees about their shared long axis it gives the octagonal prism's box, V_ratio = 1 / cos^2(pi/8).
    DECISION: a tie within a relative 1e-9 goes to the earlier candidate (the given frames, then PCA), so
    boxes that share a frame merge into a box in that frame.
    """
    as_numpy = not isinstance(points, Tensor)
    pts = torch.as_tensor(np.asarray(points, dtype=np.float64) if as_numpy else points)
    check_points(pts, "minimal_bounding_box: points")
    single = pts.ndim == 2
    if single:
        pts = pts[None]
        if candidate_frames is not None:
            candidate_frames = torch.as_tensor(candidate_frames)[None] if torch.as_tensor(candidate_frames).ndim == 3 \
                else torch.as_tensor(candidate_frames)
    pts = pts.to(torch.float64)
    frames = _pca_frames(pts)[:, None]
    if candidate_frames is not None:
        frames = torch.cat([torch.as_tensor(candidate_frames).to(pts), frames], 1)
    flush, valid = _face_flush_boxes(pts)
    frames = torch.cat([frames, flush], 1)  # (B, C', 3, 3)
    centre, half, vol = _box_in_frames(pts, frames)
    ok = torch.cat([torch.ones(frames.shape[0], frames.shape[1] - flush.shape[1], dtype=torch.bool), valid], 1)
    vol = vol.masked_fill(~ok, float("inf"))
    best_vol = vol.min(1, keepdim=True).values
    best = (vol <= best_vol * (1 + 1e-9)).to(torch.int8).argmax(1)  # the first frame within the tolerance
    idx = torch.arange(pts.shape[0])
    r, t, s = matrix_to_quaternion(frames[idx, best]), centre[idx, best], half[idx, best]
    if single:
        r, t, s = r[0], t[0], s[0]
    return (r.numpy(), t.numpy(), s.numpy()) if as_numpy else (r, t, s)


def cuboids_minimal_box(rotation: Tensor, translation: Tensor, half_size: Tensor):
    """Minimal-volume box of each group of cuboids (the union of their corners; minimal_bounding_box with the
    cuboids' frames as the first candidates). rotation (B, G, 4), translation (B, G, 3), half_size (B, G, 3)
    -> (B, 4), (B, 3), (B, 3)."""
    check_cuboid_arrays(rotation, translation, half_size, "cuboids_minimal_box")
    B, G, _ = half_size.shape
    pts = corners(rotation, translation, half_size).reshape(B, G * 8, 3)
    return minimal_bounding_box(pts, quaternion_to_matrix(rotation))


# -------------------------------------------------------------------------------------------------
# Meshes for export and viewing (numpy; one cuboid set, not batched)
def cuboid_mesh_arrays(rotation, translation, half_size):
    """Vertices (8M, 3) and outward-wound triangles (12M, 3) and the cuboid of every triangle (12M,)."""
    r = torch.as_tensor(np.asarray(rotation), dtype=torch.float64).reshape(1, -1, 4)
    t = torch.as_tensor(np.asarray(translation), dtype=torch.float64).reshape(1, -1, 3)
    s = torch.as_tensor(np.asarray(half_size), dtype=torch.float64).reshape(1, -1, 3)
    M = s.shape[1]
    verts = corners(r, t, s)[0].reshape(M * 8, 3).numpy()
    faces = (FACE_TRIANGLES[None] + 8 * np.arange(M)[:, None, None]).reshape(M * 12, 3)
    owner = np.repeat(np.arange(M), 12)
    return verts, faces, owner


def index_colors(index, alpha: int = 255) -> np.ndarray:
    """A stable RGBA colour (uint8) per global cuboid index: the same index, the same colour everywhere."""
    index = np.asarray(index, dtype=np.int64)
    golden = 0.618033988749895
    hue = np.mod(index * golden, 1.0)
    import colorsys

    rgb = np.array([colorsys.hsv_to_rgb(h, 0.65, 0.95) for h in hue.ravel()]).reshape(*index.shape, 3)
    rgba = np.concatenate([rgb * 255, np.full((*index.shape, 1), alpha)], -1)
    return rgba.astype(np.uint8)


def to_trimesh(rotation, translation, half_size, index=None):
    """One trimesh.Trimesh holding all cuboids, faces coloured by cuboid index.

    Vertices are not shared between cuboids, so each cuboid stays its own closed component.
    """
    import trimesh

    verts, faces, owner = cuboid_mesh_arrays(rotation, translation, half_size)
    idx = np.arange(len(verts) // 8) if index is None else np.asarray(index)
    mesh = trimesh.Trimesh(verts, faces, process=False)
    mesh.visual.face_colors = index_colors(idx[owner])
    return mesh


def to_pyvista(rotation, translation, half_size, index=None):
    """A pyvista.PolyData of the cuboids with cell data 'index' (global cuboid index) and 'rgba'."""
    import pyvista as pv

    verts, faces, owner = cuboid_mesh_arrays(rotation, translation, half_size)
    idx = np.arange(len(verts) // 8) if index is None else np.asarray(index)
    cells = np.hstack([np.full((len(faces), 1), 3), faces]).ravel()
    poly = pv.PolyData(verts, cells)
    poly.cell_data["index"] = idx[owner]
    poly.cell_data["rgba"] = index_colors(idx[owner])
    return poly
