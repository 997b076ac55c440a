"""The paper's reconstruction metrics (CD, volumetric IoU on 128³, Num) and three of structure (F-score, stray
cuboids, uncovered surface).

Paper, section "Structured Shape Reconstruction": "We uniformly sample 2048 points on the ground-truth
shape surface and the predicted cuboid surface" (CD), "Intersection over Union (IoU) on a uniformly
sampled grid with the size of 128³", and "the mean number of used cuboid primitives (Num)".

Every metric here works in the normalised frame of the data (unit bounding-box diagonal, centred;
see grid.py), on the cuboids that are kept (γ > 0.5, after merging if merging was asked for), and is
seeded: the same cuboids, data and seed give the same numbers.

Chamfer distance, which variant
-------------------------------
With a = 2048 points on the ground truth and b = 2048 on the cuboids, and d(x, Y) = min_y ||x - y||:

    CD = 1/2 ( mean_a d(a, b) + mean_b d(b, a) )          default: unsquared, mean of the two directions
    squared=True   uses d² (the Paschalidou / PyTorch3D / point-cloud-utils convention)
    reduction="sum" adds the two directions instead of averaging them (3DILG's `cd`)

The paper does not define its CD. We take the default to be its table's: its values (0.025 to 0.04
on shapes of unit diagonal) are the size of a mean point-to-surface distance of a coarse abstraction
(1 to 4 % of the diagonal). Squared distances of that size would mean a typical error of 16 to 20 %
of the diagonal, which the paper's pictures do not show; and a public re-evaluation of CAS (the
paper's main comparison) with squared distances gave 0.004 against CAS's published 0.04. The factor 2
between "mean" and "sum" cannot be settled from the paper; the mean is the 0.5 · (a→b + b→a) reduction
of the ONet and DPF-Net evaluations, so it is the default, and `reduction="sum"` is one switch away.

IoU
---
Prediction: the union of the kept cuboids, tested at the 128³ cell centres of grid.py (closed boxes:
a centre on a face is inside). Ground truth: the dataset's `occupancy` (grid.pack of the robust inside
test made by `prepare` at the same cell centres). IoU = |P ∧ G| / |P ∨ G| per shape, as a fraction;
the category value is the mean over shapes.

Structure (beyond the paper): a floating stick or a missing leg is a few percent of the volume and of
the surface, so IoU and CD barely move; these three see it (thresholds below, in units of the diagonal).
"""

from __future__ import annotations

import numpy as np
import torch
from scipy.spatial import cKDTree

from fine2coarse import grid
from fine2coarse.cuboids import CuboidSet
from fine2coarse.data.sampling import subsample
from fine2coarse.geometry import _point_cuboid_distance, _sample_surface, corners, points_inside, surface_area

NUM_CD_POINTS = 2048  # the paper: 2048 points on each side


# -------------------------------------------------------------------------------------------------
# Argument checks: every public function here checks its inputs and raises ValueError naming the argument.
def _points(x, name: str, fn: str) -> np.ndarray:
    """A finite (N, 3) float64 array, or ValueError naming `name`, its shape and the expected one."""
    try:
        a = np.asarray(x.detach().cpu() if isinstance(x, torch.Tensor) else x, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{fn}: {name} is not an array of numbers") from None
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"{fn}: {name} has shape {a.shape}, expected (N, 3)")
    if not np.isfinite(a).all():
        raise ValueError(f"{fn}: {name} holds NaN or infinite values")
    return a


def check_cuboid_set(cuboids, fn: str) -> None:
    """A CuboidSet with finite parameters, half sizes >= 0 and non-zero quaternions.

    DECISION: a half size of exactly 0 is allowed here: the k-means baseline's box of a cluster of one or
    of collinear points is flat, and it is scored like any other abstraction (geometry's entries refuse it).
    """
    if not isinstance(cuboids, CuboidSet):
        raise ValueError(f"{fn}: cuboids is a {type(cuboids).__name__}, expected a CuboidSet")
    for name in ("rotation", "translation", "half_size"):
        if not np.isfinite(getattr(cuboids, name)).all():
            raise ValueError(f"{fn}: {cuboids.source or 'cuboid set'}: {name} holds NaN or infinite values")
    if (cuboids.half_size < 0).any():
        raise ValueError(f"{fn}: {cuboids.source or 'cuboid set'}: negative half_size; expected half extents >= 0")
    if len(cuboids) and (np.linalg.norm(cuboids.rotation, axis=1) <= 1e-12).any():
        raise ValueError(f"{fn}: {cuboids.source or 'cuboid set'}: a zero quaternion; expected non-zero (w, x, y, z)")


# -------------------------------------------------------------------------------------------------
# Chamfer distance
def chamfer_distance(a: np.ndarray, b: np.ndarray, squared: bool = False, reduction: str = "mean",
                     tree_a=None, tree_b=None) -> float:
    """Symmetric Chamfer distance between point sets a (N, 3) and b (N', 3), in float64 (see the module docstring).

    tree_a, tree_b: scipy cKDTrees already built on a / b (ICP registers many sets onto one target; the
    symmetry detection's Delta, downstream/symmetry.chamfer_squared, is this with squared=True, reduction="sum")."""
    if reduction not in ("mean", "sum"):
        raise ValueError(f"chamfer_distance: reduction={reduction!r}, expected 'mean' or 'sum'")
    a = _points(a, "a", "chamfer_distance")
    b = _points(b, "b", "chamfer_distance")
    if len(a) == 0 or len(b) == 0:
        raise ValueError(f"chamfer_distance: empty point set ({len(a)} and {len(b)} points)")
    d_ab = (cKDTree(b) if tree_b is None else tree_b).query(a, k=1)[0]  # (N,)
    d_ba = (cKDTree(a) if tree_a is None else tree_a).query(b, k=1)[0]  # (N',)
    if squared:
        d_ab, d_ba = d_ab**2, d_ba**2
    total = d_ab.mean() + d_ba.mean()
    return float(total / 2 if reduction == "mean" else total)


def sample_cuboid_surfaces(cuboids: CuboidSet, n: int = NUM_CD_POINTS, seed: int = 0) -> np.ndarray:
    """n points uniform on the union of the cuboids' surfaces (area-proportional across cuboids). -> (n, 3).

    Each cuboid gets its share of the n points by stratified inverse-CDF sampling over the cuboid areas
    (u_k = (k + U) / n), so the counts are proportional to the areas up to one point; within a cuboid,
    `geometry.sample_surface` spreads them over its faces by area. Overlaps are not removed: like the
    surface the network is trained on, this is the surface of every kept cuboid.
    """
    check_cuboid_set(cuboids, "sample_cuboid_surfaces")
    M = len(cuboids)
    if M == 0:
        raise ValueError(f"{cuboids.source or 'cuboid set'}: no cuboids to sample")
    gen = torch.Generator().manual_seed(int(seed))
    r, t, s = cuboids.tensors(torch.float64)  # (1, M, 4), (1, M, 3), (1, M, 3)
    areas = surface_area(s[0]).clamp_min(0)  # (M,)
    if not float(areas.sum()) > 0:
        raise ValueError(f"{cuboids.source or 'cuboid set'}: all cuboids have zero surface area")
    cdf = torch.cumsum(areas, 0) / areas.sum()
    u = (torch.arange(n, dtype=torch.float64) + torch.rand(n, dtype=torch.float64, generator=gen)) / n
    owner = torch.searchsorted(cdf, u, right=True).clamp_max(M - 1)  # (n,)
    counts = torch.bincount(owner, minlength=M)
    out = []
    for m in torch.nonzero(counts).flatten().tolist():
        pts = _sample_surface(r[:, m : m + 1], t[:, m : m + 1], s[:, m : m + 1], int(counts[m]), generator=gen)
        out.append(pts.reshape(-1, 3))
    return torch.cat(out).numpy()


def sample_ground_truth(surface_points: np.ndarray, n: int = NUM_CD_POINTS, seed: int = 0) -> np.ndarray:
    """n of the dataset's surface points (uniform on the mesh), drawn without replacement. -> (n, 3)."""
    surface_points = _points(surface_points, "surface_points", "sample_ground_truth")
    P = len(surface_points)
    if P < n:
        raise ValueError(f"surface_points: {P} points, but the Chamfer distance needs at least {n}")
    # always_draw: a set of exactly n points comes back permuted, as it always has (the tables' last digits)
    return subsample(np.asarray(surface_points, dtype=np.float64), n, np.random.default_rng(int(seed)),
                     always_draw=True)


def cuboid_chamfer(
    cuboids: CuboidSet,
    surface_points: np.ndarray,
    n: int = NUM_CD_POINTS,
    seed: int = 0,
    squared: bool = False,
    reduction: str = "mean",
) -> float:
    """CD between n ground-truth surface points and n points on the cuboids' surfaces, both seeded by `seed`."""
    gt = sample_ground_truth(surface_points, n, seed)
    pred = sample_cuboid_surfaces(cuboids, n, seed)
    return chamfer_distance(gt, pred, squared=squared, reduction=reduction)


# -------------------------------------------------------------------------------------------------
# IoU
def cuboid_occupancy(cuboids: CuboidSet, points: np.ndarray | None = None, chunk: int = 1 << 21) -> np.ndarray:
    """Whether each point lies in the union of the cuboids. points (N, 3) -> bool (N,).

    Chunked so that at most `chunk` point-cuboid pairs are tested at once (memory O(chunk)).
    For the evaluation grid use `grid_occupancy`, which tests only the cells near each cuboid.
    """
    check_cuboid_set(cuboids, "cuboid_occupancy")
    points = _points(points, "points", "cuboid_occupancy")
    N, M = len(points), len(cuboids)
    occ = np.zeros(N, dtype=bool)
    if M == 0:
        return occ
    r, t, s = cuboids.tensors(torch.float64)
    pts = torch.as_tensor(points, dtype=torch.float64)
    step = max(1024, chunk // M)
    for lo in range(0, N, step):
        inside = points_inside(pts[None, lo : lo + step], r, t, s)  # (1, n, M)
        occ[lo : lo + step] = inside[0].any(-1).numpy()
    return occ


def grid_occupancy(cuboids: CuboidSet, resolution: int = grid.RESOLUTION) -> np.ndarray:
    """The union of the cuboids at the cell centres of grid.py. -> bool (res³,) in 'ij' order.

    Each cuboid is tested only at the cell centres inside its axis-aligned bounding box (the exact
    inside test of geometry.points_inside on that block), so the cost is the cuboids' box volume,
    not res³ × M.
    """
    check_cuboid_set(cuboids, "grid_occupancy")
    if isinstance(resolution, bool) or not isinstance(resolution, (int, np.integer)) or resolution < 1:
        raise ValueError(f"grid_occupancy: resolution = {resolution!r}, expected a whole number >= 1")
    occ = np.zeros((resolution,) * 3, dtype=bool)
    if len(cuboids) == 0:
        return occ.ravel()
    centres = grid.cell_centres(resolution)
    step = 2 * grid.EXTENT / resolution
    r, t, s = cuboids.tensors(torch.float64)
    box = corners(r, t, s)[0]  # (M, 8, 3)
    lo_w, hi_w = box.min(1).values.numpy(), box.max(1).values.numpy()  # (M, 3)
    # index range of the cell centres c_i = -extent + step (i + 1/2) within [lo, hi], one cell of slack
    lo_i = np.clip(np.floor((lo_w + grid.EXTENT) / step - 0.5).astype(int) - 1, 0, resolution)
    hi_i = np.clip(np.ceil((hi_w + grid.EXTENT) / step - 0.5).astype(int) + 2, 0, resolution)
    for m in range(len(cuboids)):
        (x0, y0, z0), (x1, y1, z1) = lo_i[m], hi_i[m]
        if x1 <= x0 or y1 <= y0 or z1 <= z0:
            continue
        block = np.stack(np.meshgrid(centres[x0:x1], centres[y0:y1], centres[z0:z1], indexing="ij"), -1)
        pts = torch.as_tensor(block.reshape(1, -1, 3))
        inside = points_inside(pts, r[:, m : m + 1], t[:, m : m + 1], s[:, m : m + 1])[0, :, 0]
        occ[x0:x1, y0:y1, z0:z1] |= inside.numpy().reshape(block.shape[:3])
    return occ.ravel()


def iou(pred: np.ndarray, gt: np.ndarray) -> float:
    """|pred ∧ gt| / |pred ∨ gt| of two boolean occupancies of the same shape (1 when both are empty).
    Occupancies of numbers must hold only 0 and 1 (a NaN or a 0.7 is refused, not read as occupied)."""
    checked = []
    for name, a in (("pred", pred), ("gt", gt)):
        a = np.asarray(a)
        if a.size == 0:
            raise ValueError(f"iou: {name} has no cells, expected an occupancy grid")
        if a.dtype != bool and (a.dtype.kind not in "fiu" or not np.isin(a, (0, 1)).all()):
            raise ValueError(f"iou: {name} ({a.dtype}) holds values other than 0 and 1, expected a boolean occupancy")
        checked.append(a.astype(bool).ravel())
    pred, gt = checked
    if pred.shape != gt.shape:
        raise ValueError(f"iou: occupancies of different sizes {pred.shape} and {gt.shape}")
    union = np.count_nonzero(pred | gt)
    # DECISION: an empty prediction of an empty shape is a perfect reconstruction.
    return 1.0 if union == 0 else float(np.count_nonzero(pred & gt) / union)


def cuboid_iou(cuboids: CuboidSet, occupancy: np.ndarray, resolution: int = grid.RESOLUTION) -> float:
    """IoU of the union of the cuboids with the ground-truth occupancy on the res³ grid: the dataset's
    packed bits (uint8, grid.pack) or an unpacked bool array (res³,)."""
    occupancy = np.asarray(occupancy)
    if occupancy.dtype != bool and occupancy.dtype != np.uint8:
        raise ValueError(f"cuboid_iou: occupancy has dtype {occupancy.dtype}, expected bool (res³,) or packed uint8")
    if occupancy.dtype == np.uint8 and occupancy.size * 8 != resolution**3:  # unpack would pad a truncated grid
        raise ValueError(f"cuboid_iou: packed occupancy of {occupancy.size} bytes, expected {resolution**3 // 8} "
                         f"(the {resolution}^3 grid)")
    gt = occupancy.ravel() if occupancy.dtype == bool else grid.unpack(occupancy, resolution)
    pred = grid_occupancy(cuboids, resolution)
    return iou(pred, gt)


def ground_truth_occupancy(shape: dict, resolution: int = grid.RESOLUTION) -> np.ndarray:
    """bool (res³,) of a prepared shape: its packed `occupancy`, or computed from a stored mesh."""
    if "occupancy" in shape and len(shape["occupancy"]):
        return grid.unpack(shape["occupancy"], resolution)
    if "mesh_vertices" in shape:
        from fine2coarse.data.dataset import occupancy_of

        return occupancy_of(shape, resolution)
    raise ValueError(f"{shape.get('source', 'shape')}: prepared shape lacks the key 'occupancy'")


# -------------------------------------------------------------------------------------------------
# Structure: F-score, stray cuboids, uncovered surface (lengths in units of the unit bounding-box diagonal)
# DECISION: tau = 2 % of the diagonal, the F-score distance of Tatarchenko et al. (CVPR 2019) for shapes of unit size:
# a part's surface within it counts as reconstructed, a box offset by a plate's thickness does not.
FSCORE_TAU = 0.02
# DECISION: a cuboid is stray when the median distance of its surface to the shape exceeds 5 % of the diagonal: more
# than twice tau, so a box a little too large (its faces 1-3 % off the part) is not stray, one floating beside it is.
STRAY_DISTANCE = 0.05
# DECISION: a surface point is uncovered when it is farther than 3 % of the diagonal from every solid cuboid: a leg
# or a wheel left out is farther than that from its neighbours, a part boxed a little too tight is not.
UNCOVERED_DISTANCE = 0.03
STRAY_SAMPLES = 256  # surface samples per cuboid for its median distance


def cuboid_distances(points, cuboids: CuboidSet, solid: bool = False, chunk: int = 1 << 20) -> np.ndarray:
    """Distance of each point to the nearest cuboid, float64: to its surface (solid=False, also from inside) or to
    the solid box (solid=True, 0 inside). points (N, 3) -> (N,). Chunked to `chunk` point-cuboid pairs at a time."""
    check_cuboid_set(cuboids, "cuboid_distances")
    pts = _points(points, "points", "cuboid_distances")
    if len(cuboids) == 0:
        return np.full(len(pts), np.inf)
    r, t, s = cuboids.tensors(torch.float64)
    out = np.empty(len(pts))
    step = max(1024, chunk // len(cuboids))
    for lo in range(0, len(pts), step):
        d = _point_cuboid_distance(torch.as_tensor(pts[None, lo:lo + step]), r, t, s, solid)  # (1, n, M)
        out[lo:lo + step] = d[0].min(-1).values.numpy()
    return out


def fscore(cuboids: CuboidSet, surface_points, tau: float = FSCORE_TAU, n: int = NUM_CD_POINTS,
           seed: int = 0) -> dict:
    """{"precision", "recall", "fscore"} at distance tau (Tatarchenko et al. 2019).

    precision: share of n points sampled on the cuboids' surfaces (area-proportional, sample_cuboid_surfaces)
    within tau of the shape's surface (its nearest surface point); recall: share of the shape's surface points
    within tau of the cuboids' surfaces (exact distance); F = 2 P R / (P + R) (0 when both are 0).
    """
    gt = _points(surface_points, "surface_points", "fscore")
    if len(gt) == 0:
        raise ValueError("fscore: surface_points is empty")
    pred = sample_cuboid_surfaces(cuboids, n, seed)
    precision = float(np.mean(cKDTree(gt).query(pred, k=1)[0] <= tau))
    recall = float(np.mean(cuboid_distances(gt, cuboids) <= tau))
    f = 0.0 if precision + recall == 0 else 2 * precision * recall / (precision + recall)
    return {"precision": precision, "recall": recall, "fscore": f}


def stray_cuboids(cuboids: CuboidSet, surface_points, threshold: float = STRAY_DISTANCE,
                  samples: int = STRAY_SAMPLES, seed: int = 0, tree=None) -> np.ndarray:
    """Whether each cuboid is stray: the median distance of `samples` points on its surface to the shape's
    surface points exceeds `threshold`. -> bool (M,). tree: a cKDTree already built on surface_points."""
    check_cuboid_set(cuboids, "stray_cuboids")
    gt = _points(surface_points, "surface_points", "stray_cuboids")
    if len(cuboids) == 0:
        return np.zeros(0, dtype=bool)
    r, t, s = cuboids.tensors(torch.float64)
    gen = torch.Generator().manual_seed(int(seed))
    pts = _sample_surface(r, t, s, int(samples), generator=gen)[0].numpy()  # (M, J, 3)
    d = (cKDTree(gt) if tree is None else tree).query(pts.reshape(-1, 3), k=1)[0].reshape(len(cuboids), -1)
    return np.median(d, axis=1) > threshold


def uncovered_share(cuboids: CuboidSet, surface_points, threshold: float = UNCOVERED_DISTANCE) -> float:
    """Share of the shape's surface points farther than `threshold` from every solid cuboid."""
    gt = _points(surface_points, "surface_points", "uncovered_share")
    if len(gt) == 0:
        raise ValueError("uncovered_share: surface_points is empty")
    return float(np.mean(cuboid_distances(gt, cuboids, solid=True) > threshold))


def structure_metrics(cuboids: CuboidSet, surface_points, seed: int = 0) -> dict:
    """{"fscore", "precision", "recall", "stray" (count), "uncovered" (share)} of kept cuboids on one shape."""
    out = fscore(cuboids, surface_points, seed=seed)
    out["stray"] = int(stray_cuboids(cuboids, surface_points, seed=seed).sum())
    out["uncovered"] = uncovered_share(cuboids, surface_points)
    return out


# -------------------------------------------------------------------------------------------------
# All of them for one shape
def shape_metrics(
    cuboids: CuboidSet,
    shape: dict,
    seed: int = 0,
    squared: bool = False,
    reduction: str = "mean",
    resolution: int = grid.RESOLUTION,
) -> dict:
    """{"num", "cd", "iou", "fscore", "precision", "recall", "stray", "uncovered"} of kept cuboids against one
    prepared shape (a dict with `surface_points`, `occupancy`)."""
    if "surface_points" not in shape:
        raise ValueError(f"{shape.get('source', 'shape')}: prepared shape lacks the key 'surface_points'")
    check_cuboid_set(cuboids, "shape_metrics")
    key = f"_gt_occupancy_{resolution}"
    if key not in shape:  # unpacked once per shape, reused by every method
        shape[key] = ground_truth_occupancy(shape, resolution)
    return {
        "num": int(len(cuboids)),
        "cd": cuboid_chamfer(cuboids, shape["surface_points"], seed=seed, squared=squared, reduction=reduction),
        "iou": cuboid_iou(cuboids, shape[key], resolution),
        **structure_metrics(cuboids, shape["surface_points"], seed=seed),
    }


def shape_seed(seed: int, source: str) -> int:
    """A per-shape seed from the run seed and the shape's source name: independent of order and subset."""
    import zlib

    return (int(seed) * 1_000_003 + zlib.crc32(str(source).encode())) % (2**31)
