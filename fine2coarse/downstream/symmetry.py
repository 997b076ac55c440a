"""Partial symmetry detection from a cuboid abstraction (the paper's section "Partial Symmetry Detection").

The paper's protocol:
1. Sample a surface point cloud X_S of the shape and take, for each kept cuboid C_m, the points it encloses,
   X_m = {x in X_S : x inside C_m enlarged by eps_size} (`part_point_sets`).
2. Register every pair X_i, X_j with the iterative closest point algorithm (Besl & McKay), reflections
   allowed: x -> A x + b with A orthogonal, det(A) = +1 or -1 (`register`).
3. Mark the pair symmetric, M^sym_ij = 1, when the Chamfer distance after registration is below theta_sym:
   Delta_ij < theta_sym (here, by default, its excess over the sampling floor: Delta*_ij < theta_sym, below).
4. Symmetry groups = the connected components of the graph M^sym (`detect_symmetries`).

The distance and its scale (what theta_sym refers to). Delta_ij is the *squared* Chamfer distance summed over
both directions, Delta(X, Y) = mean_X min_Y |x - y|^2 + mean_Y min_X |x - y|^2, the default of PyTorch3D's
`chamfer_distance`, which the first author's own ICP symmetry code scores with (references.md section 7).
The paper gives theta_sym = 5e-4 (1e-3 for tables) but not the frame.
DECISION: Delta is measured on the shape scaled to bounding-box diagonal `frame_scale` = 2
(`config.symmetry_frame_scale`): our unit-diagonal frame times 2, about the [-1, 1] frame of 3DILG whose
pipeline the paper's encoder follows: there theta_sym falls between congruent and distinct parts; on the unit
diagonal it would call a chair's seat and its back symmetric (evidence: docs/results.md#partial-symmetry).

The sampling floor. Delta of point samples is biased upwards by the sampling itself: two independent uniform
samplings of one surface with densities rho_i and rho_j points per unit area are Delta ~ 1 / (pi rho_i) + 1 / (pi rho_j)
apart (the mean squared nearest-neighbour distance of a planar Poisson sample is 1 / (pi rho)). On the
diagonal-2 frame with the 4096 points a prepared dataset stores, that floor (about 7e-4 between two chair
legs) exceeds theta_sym, so congruent parts would never be found; with 65536 points it is 5e-5.
DECISION: the symmetry test compares theta_sym with the excess over the floor,

    Delta*_ij = Delta_ij - (S_i + S_j) / 4,     S_m = Delta(random half of X_m, the other half)

since S_m ~ 4 / (pi rho_m) estimates each set's own floor (`sampling_floor`, mean of 3 random splits).
Delta*_ij tends to Delta_ij as the sampling gets denser, so theta_sym keeps the meaning it has for a densely
sampled shape whatever the number of points (measured: docs/results.md#partial-symmetry).
`floor_correction=False` applies theta_sym to the raw Delta, as the paper's text reads.

ICP with reflections: each iteration pairs every moved source point with its nearest target point (scipy's
cKDTree) and solves the orthogonal Procrustes problem without det(A) = +1, min sum_p |A x_p + b - y_p|^2:
H = sum_p (x_p - x_mean)(y_p - y_mean)^T = U S V^T -> A = V U^T, b = y_mean - A x_mean.
Starts (ICP finds the nearest local minimum): the 8 axis reflections, the same with quarter turns about each
axis, and the 8 maps of cuboid i's axes onto cuboid j's (R_j D R_i^T), centroid to centroid; the best few run to
convergence, and the smallest Delta over all starts is the pair's distance.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
import torch
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from fine2coarse import geometry
from fine2coarse.cuboids import CuboidSet
from fine2coarse.data.sampling import subsample
from fine2coarse.metrics import chamfer_distance

# The 8 axis reflections / sign matrices diag(+-1, +-1, +-1), identity first.
AXIS_REFLECTIONS = np.array([np.diag(s) for s in itertools.product((1.0, -1.0), repeat=3)])


def _quarter_turns() -> np.ndarray:
    """Rotations by 90 degrees about x, y and z, (3, 3, 3)."""
    out = []
    for axis in range(3):
        R = np.zeros((3, 3))
        u, v = (axis + 1) % 3, (axis + 2) % 3
        R[axis, axis] = 1.0
        R[v, u], R[u, v] = 1.0, -1.0
        out.append(R)
    return np.array(out)


QUARTER_TURNS = _quarter_turns()


# -------------------------------------------------------------------------------------------------
# Step 1: the points each cuboid encloses
def part_point_sets(points: np.ndarray, cuboids: CuboidSet, eps_size: float) -> list[np.ndarray]:
    """X_m: the surface points inside each cuboid enlarged by eps_size. points (N, 3) -> list of M arrays (N_m, 3).

    The enlargement adds eps_size to every half-size (the convention of merging, config.eps_size), so
    points lying on a cuboid's face, or just off it, belong to it. A point may belong to several cuboids.
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
        raise ValueError(f"part_point_sets: expected surface points of shape (N, 3) with N > 0, got {points.shape}")
    if len(cuboids) == 0:
        raise ValueError(f"part_point_sets: the cuboid set of {cuboids.source or 'this shape'!r} is empty")
    r, t, s = cuboids.tensors()
    inside = geometry.points_inside(torch.as_tensor(points)[None], r, t, s + eps_size)[0].numpy()  # (N, M)
    return [points[inside[:, m]] for m in range(len(cuboids))]


# -------------------------------------------------------------------------------------------------
# Step 2: ICP with reflections
def chamfer_squared(x: np.ndarray, y: np.ndarray, tree_x=None, tree_y=None) -> float:
    """Delta(X, Y) = mean_x min_y |x-y|^2 + mean_y min_x |x-y|^2 (squared, summed over both directions).

    The evaluation's Chamfer distance (metrics.chamfer_distance) with squared=True, reduction="sum": kept as a
    name because Delta is the symmetry criterion's own (module docstring), and ICP passes the target's k-d tree."""
    return chamfer_distance(x, y, squared=True, reduction="sum", tree_a=tree_x, tree_b=tree_y)


def best_orthogonal_transform(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """argmin over orthogonal A (det +-1) and b of sum_p |A x_p + b - y_p|^2. x, y (P, 3) -> A (3, 3), b (3,)."""
    cx, cy = x.mean(0), y.mean(0)
    H = (x - cx).T @ (y - cy)
    U, _, Vt = np.linalg.svd(H)
    A = Vt.T @ U.T  # no det correction: reflections allowed
    return A, cy - A @ cx


@dataclass
class Registration:
    """The result of `register`: y ~ A x + b, and Delta after registration."""

    A: np.ndarray
    b: np.ndarray
    chamfer: float
    iterations: int
    reflection: bool = field(init=False)

    def __post_init__(self) -> None:
        self.reflection = bool(np.linalg.det(self.A) < 0)

    def apply(self, x: np.ndarray) -> np.ndarray:
        return x @ self.A.T + self.b


def _icp(source, target, tree_t, A, b, iterations, tol):
    prev = np.inf
    it = 0
    for it in range(1, iterations + 1):
        d, nn = tree_t.query(source @ A.T + b)
        err = float(np.mean(d**2))
        if prev - err <= tol * max(prev, 1e-12):
            break
        prev = err
        A, b = best_orthogonal_transform(source, target[nn])
    return A, b, it


def register(
    source: np.ndarray,
    target: np.ndarray,
    inits: np.ndarray | None = None,
    coarse_iterations: int = 6,
    coarse_points: int = 256,
    keep: int = 4,
    iterations: int = 60,
    tol: float = 1e-6,
    stop_below: float | None = None,
) -> Registration:
    """Register `source` (P, 3) onto `target` (Q, 3) by ICP over orthogonal transforms, from several starts.

    inits (K, 3, 3): orthogonal start matrices, applied about the source centroid and moved onto the
    target centroid (default: the 8 axis reflections and their quarter turns, 32 starts). Coarse stage:
    each start runs `coarse_iterations` on at most `coarse_points` points of each set (fixed seed). Fine
    stage: the best `keep` run on all points up to `iterations` (relative tolerance `tol`). With
    `stop_below`, the fine stage stops at the first result whose Delta is below it (enough to call a pair
    symmetric). Returns the registration with the smallest Delta (computed on all points).
    """
    source = np.asarray(source, dtype=np.float64)
    target = np.asarray(target, dtype=np.float64)
    if len(source) < 3 or len(target) < 3:
        raise ValueError(f"register: need at least 3 points per set, got {len(source)} and {len(target)}")
    if inits is None:
        inits = default_inits()
    rng = np.random.default_rng(0)
    src_c, tgt_c = subsample(source, coarse_points, rng), subsample(target, coarse_points, rng)
    tree_c = cKDTree(tgt_c)
    cs, ct = source.mean(0), target.mean(0)
    coarse = []
    for A0 in inits:
        A, b, _ = _icp(src_c, tgt_c, tree_c, A0, ct - A0 @ cs, coarse_iterations, tol)
        d, _ = tree_c.query(src_c @ A.T + b)
        coarse.append((float(np.mean(d**2)), A, b))
    coarse.sort(key=lambda c: c[0])
    tree_t = cKDTree(target)
    best = None
    for _, A, b in coarse[:keep]:
        A, b, it = _icp(source, target, tree_t, A, b, iterations, tol)
        cd = chamfer_squared(source @ A.T + b, target, tree_y=tree_t)
        if best is None or cd < best.chamfer:
            best = Registration(A, b, cd, it)
        if stop_below is not None and best.chamfer < stop_below:
            break
    return best


def default_inits(frame_i: np.ndarray | None = None, frame_j: np.ndarray | None = None) -> np.ndarray:
    """Start matrices (K, 3, 3): the 8 axis reflections D, D composed with a quarter turn about x, y, z,
    and, given the two cuboids' frames (columns = axes), the 8 maps R_j D R_i^T of cuboid axes onto cuboid axes."""
    mats = list(AXIS_REFLECTIONS)
    mats += [D @ Q for Q in QUARTER_TURNS for D in AXIS_REFLECTIONS]
    if frame_i is not None and frame_j is not None:
        mats += [frame_j @ D @ frame_i.T for D in AXIS_REFLECTIONS]
    return np.array(mats)


def sampling_floor(x: np.ndarray, rng: np.random.Generator, splits: int = 3) -> float:
    """S = Delta between two random halves of x, averaged over `splits` random splits (~ 4 / (pi rho))."""
    if len(x) < 4:
        return 0.0
    vals = []
    for _ in range(splits):
        perm = rng.permutation(len(x))
        half = len(x) // 2
        vals.append(chamfer_squared(x[perm[:half]], x[perm[half:]]))
    return float(np.mean(vals))


# -------------------------------------------------------------------------------------------------
# Steps 3 and 4: the symmetry matrix and its connected components
@dataclass
class SymmetryResult:
    """Partial symmetries of one shape.

    cuboids: the kept cuboids C_m (M). part_points: X_m per cuboid (after subsampling).
    chamfer (M, M): Delta after registering X_i onto X_j for i < j, mirrored; inf where a part had too
    few points to register; 0 on the diagonal; on the scale of `frame_scale`. symmetric (M, M) bool:
    M^sym. groups: the connected components of M^sym as lists of cuboid positions, every cuboid in exactly
    one group (a part symmetric to nothing is a group of one); largest first. theta_sym: the threshold
    used. registrations[(i, j)]: the map of X_i onto X_j (in the cuboids' frame). excess (M, M): Delta*_ij,
    the value compared with theta_sym (equal to `chamfer` without floor correction); floors (M,): S_m.
    """

    cuboids: CuboidSet
    part_points: list
    chamfer: np.ndarray
    symmetric: np.ndarray
    groups: list
    theta_sym: float
    frame_scale: float = 2.0
    registrations: dict = field(default_factory=dict)
    excess: np.ndarray | None = None  # Delta*_ij = Delta_ij minus the sampling floor (what theta_sym tests)
    floors: np.ndarray | None = None  # S_m per part

    def group_of(self) -> np.ndarray:
        """(M,) the group number of each cuboid (position in `groups`)."""
        out = np.zeros(len(self.cuboids), dtype=np.int64)
        for g, members in enumerate(self.groups):
            out[members] = g
        return out

    def to_dict(self) -> dict:
        """JSON: the cuboids as `abstract` writes them, plus `groups` (indices into `cuboids`), theta_sym
        and the symmetric pairs with their Delta."""
        excess = self.chamfer if self.excess is None else self.excess
        pairs = [
            [int(i), int(j), float(self.chamfer[i, j]), float(excess[i, j])]
            for i, j in zip(*np.nonzero(np.triu(self.symmetric, 1)))
        ]
        return {
            **self.cuboids.to_dict(),
            "groups": [[int(i) for i in g] for g in self.groups],
            "theta_sym": self.theta_sym,
            "chamfer": "squared, summed over both directions, on shapes of bounding-box diagonal "
                       f"{self.frame_scale:g}; symmetric_pairs list [i, j, Delta, Delta minus sampling floor]",
            "symmetric_pairs": pairs,
        }


def symmetry_groups(symmetric: np.ndarray) -> list[list[int]]:
    """Connected components of a boolean (M, M) matrix, largest first, then by smallest member."""
    M = len(symmetric)
    if M == 0:
        return []
    _, comp = connected_components(csr_matrix(np.asarray(symmetric, dtype=bool)), directed=False)
    groups = [sorted(np.flatnonzero(comp == c).tolist()) for c in np.unique(comp)]
    return sorted(groups, key=lambda g: (-len(g), g[0]))


def detect_symmetries(
    points: np.ndarray,
    cuboids: CuboidSet,
    theta_sym: float,
    eps_size: float,
    frame_scale: float = 2.0,
    max_points: int = 4096,
    min_points: int = 16,
    seed: int = 0,
    progress: bool = False,
    floor_correction: bool = True,
) -> SymmetryResult:
    """Partial symmetry groups of one shape.

    points (N, 3): its surface points X_S, in the frame of the cuboids, normalised to unit bounding-box
    diagonal. Delta is measured after scaling both by `frame_scale` (the diagonal theta_sym is read on;
    module docstring), so `chamfer` and theta_sym are on that scale. With `floor_correction` (default),
    theta_sym tests Delta minus the sampling floor (module docstring).

    DECISION: each X_m is subsampled to at most `max_points` (fixed seed) to bound the cost; ICP starts
    on at most 256 points and refines on all of them (`register`). A part with fewer than `min_points`
    points is not registered (too few to judge) and stays a group of its own. Only pairs i < j are
    registered (X_i onto X_j).
    """
    if len(cuboids) == 0:
        raise ValueError(f"detect_symmetries: the cuboid set of {cuboids.source or 'this shape'!r} is empty")
    if theta_sym <= 0:
        raise ValueError(f"detect_symmetries: theta_sym must be > 0, got {theta_sym}")
    if frame_scale <= 0:
        raise ValueError(f"detect_symmetries: frame_scale must be > 0, got {frame_scale}")
    rng = np.random.default_rng(seed)
    parts = []
    for X in part_point_sets(points, cuboids, eps_size):
        parts.append(subsample(X, max_points, rng))
    M = len(cuboids)
    frames = cuboids.axes()  # (M, 3, 3)
    chamfer = np.full((M, M), np.inf)
    np.fill_diagonal(chamfer, 0.0)
    registrations = {}
    floors = np.array([sampling_floor(frame_scale * X, rng) if floor_correction else 0.0 for X in parts])
    pairs = [(i, j) for i in range(M) for j in range(i + 1, M) if min(len(parts[i]), len(parts[j])) >= min_points]
    iterator = pairs
    if progress:
        from tqdm.auto import tqdm

        iterator = tqdm(pairs, desc=f"ICP {cuboids.source or 'shape'}", leave=False)
    for i, j in iterator:
        floor_ij = (floors[i] + floors[j]) / 4
        reg = register(frame_scale * parts[i], frame_scale * parts[j], default_inits(frames[i], frames[j]),
                       stop_below=theta_sym / 4 + floor_ij)
        chamfer[i, j] = chamfer[j, i] = reg.chamfer
        reg.b = reg.b / frame_scale  # the map in the cuboids' frame: x -> A x + b
        registrations[(i, j)] = reg
    excess = chamfer - (floors[:, None] + floors[None, :]) / 4  # Delta*_ij
    np.fill_diagonal(excess, 0.0)
    symmetric = excess < theta_sym
    np.fill_diagonal(symmetric, False)
    return SymmetryResult(cuboids, parts, chamfer, symmetric, symmetry_groups(symmetric), float(theta_sym),
                          float(frame_scale), registrations, excess, floors)
