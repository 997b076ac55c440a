"""Test-time refinement: fit each shape's kept cuboids to its own points with the training losses.

Beyond the paper. The network predicts cuboids for a whole collection at once; on a shape unlike its
training shapes they sit roughly where the parts are but fit them loosely. Refinement starts from the
network's cuboids and optimises every kept cuboid's rotation, translation and size on this one shape's
surface points X_S and volume points X_V with the reconstruction part of the training loss
(losses.py, Eqs. 1-4):

    L_refine = lambda_surf L_surf + lambda_vol L_vol,
    L_surf   = alpha L_{P->X}(P_S, X_S) + beta L_{X->P}(X_S, P_S)      S_m = surface area   (Eq. 1, Eq. 3)
    L_vol    = alpha L_{P->X}(P_V, X_V) + beta L_{X->P}(X_V, P_V)      S_m = volume

with the checkpoint's lambda, alpha, beta and S_m weighting (cfg.primitive_size_weight). The network is
not changed; L_abs has nothing to do (the count is fixed).

DECISIONS (the measurements are in docs/results.md):
  - gamma is held fixed at 1 for every kept cuboid: they are the abstraction (gamma > 0.5 kept them),
    and a gamma below 1 would let Eq. 3 blame a farther cuboid for part of a point's distance. The
    cuboids' stored gamma is returned unchanged (downstream features weight by it).
  - Every kept cuboid keeps its position in the set, its global index and its ancestor mask, so
    co-segmentation, clustering and symmetry keep working on refined abstractions.
  - Parameters: translation t; half-size s = exp(u) (always positive); rotation as an unconstrained
    quaternion, renormalised after every step (geometry.quaternion_to_matrix normalises in the forward
    pass, so the loss does not see the norm).
  - Delta_i^m of Eq. 4 is the exact point-cuboid distance (geometry.point_cuboid_distance: surface
    distance for L_surf, solid distance for L_vol): exact and cheaper than the sampled minimum.
  - J = SAMPLES_PER_CUBOID samples per cuboid for Eq. 1, drawn afresh every step from one generator per
    shape (seeded by the shape's seed), so a shape refines to the same cuboids alone or in any batch.
  - Adam with a cosine-annealed learning rate (LR -> LR / 10 over the steps).
  - A shape without volume points (a prepared point cloud) refines on L_surf alone.
Gradient steps cannot move a cuboid from the air onto a missing part: refine_with_moves adds the discrete moves
(re-seat, add, split, remove; below) between rounds of steps, the pipeline every command runs.

Shapes: B shapes, M cuboids (padded with gamma = 0 cuboids to the largest kept count of the batch),
N surface points, N_V volume points, J samples per cuboid.

    >>> refined, info = refine_cuboid_sets(sets, surfaces, volumes, cfg, steps=DEFAULT_STEPS)   # doctest: +SKIP
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import torch
from torch import Tensor

from fine2coarse import geometry
from fine2coarse.losses import points_to_primitives, primitives_to_points, sample_distances, size_weights

# DECISION: 200 steps at LR 0.02: LR 0.03 gains on real shapes and loses on the bundled ones, 400 steps gain little
# (evidence: docs/results.md#test-time-refinement).
DEFAULT_STEPS = 200
LR = 0.02  # Adam's initial learning rate (the frame has unit bounding-box diagonal)
SAMPLES_PER_CUBOID = 128  # J of Eq. 1
BATCH = 16  # shapes optimised together
# DECISION: fit all the shape's points up to POOL_POINTS (prepare's 4096), by fresh subsets of the network's input size
# each step: as good as the whole pool at the cost of the subset (evidence: docs/results.md#test-time-refinement).
# Smaller clouds are padded by repeats.
POOL_POINTS = 4096


def settings() -> dict:
    """What decides a refinement besides its number of steps, as reruns compare it (evaluate's per-shape file,
    abstract's and symmetry's JSON): a rerun after any of these changed refines again."""
    return {"lr": LR, "pool_points": POOL_POINTS, "samples_per_cuboid": SAMPLES_PER_CUBOID,
            "moves": {"rounds": MOVE_ROUNDS, "spare_share": SPARE_SHARE, "cluster_link": CLUSTER_LINK,
                      "min_cluster_share": MIN_CLUSTER_SHARE, "min_half": MIN_HALF, "radius": MOVE_RADIUS,
                      "split_gain": SPLIT_GAIN, "split_quantiles": list(SPLIT_QUANTILES)}}


# -------------------------------------------------------------------------------------------------
def _samples(kind: str, rotation: Tensor, translation: Tensor, half_size: Tensor, counts: list[int], J: int,
             generators: list[torch.Generator]) -> Tensor:
    """(B, M, J, 3) samples: shape b draws only for its counts[b] cuboids with its own generator (so the
    draw does not depend on the batch); padding cuboids get their centre, they carry gamma = 0."""
    fn = geometry.sample_surface if kind == "surf" else geometry.sample_volume
    B, M, _ = half_size.shape
    out = []
    for b in range(B):
        k = counts[b]
        p = fn(rotation[b:b + 1, :k], translation[b:b + 1, :k], half_size[b:b + 1, :k], J, generator=generators[b])
        if k < M:
            pad = translation[b:b + 1, k:].detach()[:, :, None, :].expand(1, M - k, J, 3)
            p = torch.cat([p, pad], 1)
        out.append(p)
    return torch.cat(out, 0)


def _delta_p(prim: Tensor, target: Tensor, trees) -> Tensor:
    """Delta_j^m = min_x ||x - p_j^m|| (Eq. 2), (B, M, J): the nearest target point of every sample found
    without autograd (losses.sample_distances, or a KD-tree per shape when given), the distance to it
    recomputed with autograd (the gradient of a min flows to its argmin only)."""
    if trees is None:
        return sample_distances(prim, target, x_to_p=False)[0]
    B, M, J, _ = prim.shape
    flat = prim.detach().reshape(B, M * J, 3).cpu().numpy()
    idx = torch.as_tensor(np.stack([tree.query(flat[b], k=1)[1] for b, tree in enumerate(trees)]),
                          device=prim.device)  # (B, MJ)
    nn = torch.gather(target, 1, idx[..., None].expand(-1, -1, 3))  # (B, MJ, 3)
    d = prim.reshape(B, M * J, 3) - nn
    sq = (d * d).sum(-1)
    return torch.where(sq > 0, sq.clamp_min(1e-30).sqrt(), torch.zeros_like(sq)).view(B, M, J)


def _subset(pool: Tensor, n: int, generators: list[torch.Generator]) -> Tensor:
    """(B, n, 3): n of each shape's P points (pool (B, P, 3)), drawn without replacement with its own
    generator (the whole pool, in its order, when n >= P)."""
    B, P, _ = pool.shape
    if n >= P:
        return pool
    idx = torch.stack([torch.randperm(P, generator=g)[:n] for g in generators]).to(pool.device)  # (B, n)
    return torch.gather(pool, 1, idx[..., None].expand(-1, -1, 3))


def refine_objective(rotation: Tensor, translation: Tensor, half_size: Tensor, gamma: Tensor, surface: Tensor,
                     volume: Tensor | None, cfg, J: int = SAMPLES_PER_CUBOID, generators=None,
                     counts: list[int] | None = None, volume_weight: Tensor | None = None,
                     trees: dict | None = None, subset: tuple[int, int] | None = None) -> Tensor:
    """L_refine per shape (see the module docstring). -> (B,)

    rotation (B, M, 4), translation (B, M, 3), half_size (B, M, 3); gamma (B, M) held fixed (1 for a kept
    cuboid, 0 for padding); surface X_S (B, N, 3); volume X_V (B, N_V, 3) or None; counts: the real
    cuboids of each shape (the first counts[b]; default all M); volume_weight (B,) 1 where X_V exists.
    generators: one torch.Generator per shape for the samples of Eq. 1 (default: a fresh seed-0 one each).
    trees: {"surf": [...], "vol": [...]} scipy cKDTrees of each shape's targets, to find the nearest target
    point of each sample (the same Delta as without them, faster: the chunked argmin was 40 % of a step).
    subset: (N', N_V') or None. When given, Eq. 3 averages over N' points of X_S and N_V' of X_V drawn afresh
    from each shape's generator (Eq. 2's nearest point is still searched among all of them); None: every point.
    """
    B, M, _ = half_size.shape
    counts = [M] * B if counts is None else list(counts)
    if generators is None:
        generators = [torch.Generator(device=half_size.device).manual_seed(0) for _ in range(B)]

    def term(kind: str, target: Tensor) -> Tensor:
        prim = _samples(kind, rotation, translation, half_size, counts, J, generators)
        delta_p = _delta_p(prim, target, None if trees is None else trees[kind])
        size = geometry.surface_area(half_size) if kind == "surf" else geometry.volume(half_size)
        p_to_x = primitives_to_points(prim, target, gamma, size_weights(size, cfg.primitive_size_weight), delta_p)
        x = target if subset is None else _subset(target, subset[0 if kind == "surf" else 1], generators)
        dist = geometry.point_cuboid_distance(x, rotation, translation, half_size, solid=(kind == "vol"))
        return cfg.alpha * p_to_x + cfg.beta * points_to_primitives(dist, gamma)

    loss = cfg.lambda_surf * term("surf", surface)
    if volume is not None and cfg.lambda_vol > 0:
        vol = term("vol", volume)
        loss = loss + cfg.lambda_vol * (vol if volume_weight is None else vol * volume_weight)
    return loss


# -------------------------------------------------------------------------------------------------
def _pool(points, n: int, seed: int) -> np.ndarray:
    """(n, 3): a seeded subset of n points, or, from fewer, every point and seeded repeats of some."""
    from fine2coarse.inference import fit_point_count

    points = np.asarray(points, dtype=np.float32)
    if len(points) >= n:
        return fit_point_count(points, n, seed)
    return np.concatenate([points, fit_point_count(points, n - len(points), seed)])


def refine_cuboid_sets(
    sets: list,
    surfaces: list,
    volumes: list | None,
    cfg,
    steps: int = DEFAULT_STEPS,
    lr: float = LR,
    seeds: list[int] | None = None,
    samples_per_cuboid: int = SAMPLES_PER_CUBOID,
    batch_size: int = BATCH,
    dtype: torch.dtype = torch.float32,
    progress: bool = False,
) -> tuple[list, list[dict]]:
    """Refine every cuboid of each CuboidSet on its shape's points. -> (refined sets, info per shape).

    sets: one CuboidSet per shape (the kept cuboids; all of them are refined, gamma held at 1);
    surfaces: (N_b, 3) surface points X_S per shape; volumes: (N_V, 3) volume points X_V per shape (or
    None / an empty array: L_surf only). Point clouds are brought to POOL_POINTS points by a seeded subset
    (seeds[b], default 0; a smaller cloud keeps every point and repeats some), and each step's Eq. 3 runs over
    cfg.num_points / cfg.num_volume_points of them. info: {"loss_before",
    "loss_after", "kept_start"} per shape, both losses evaluated with the same samples (the generator re-seeded), so
    they compare. A shape whose loss did not fall keeps its start (kept_start True, loss_after = loss_before).
    The refined sets keep every cuboid's position, index, ancestors, gamma, source and normalisation.
    """
    from tqdm.auto import tqdm

    if steps < 0:
        raise ValueError(f"refine: steps = {steps}, expected 0 or more optimisation steps")
    if len(surfaces) != len(sets) or (volumes is not None and len(volumes) != len(sets)):
        raise ValueError(f"refine: {len(sets)} cuboid sets but {len(surfaces)} surfaces / "
                         f"{len(volumes) if volumes is not None else 0} volumes")
    seeds = [0] * len(sets) if seeds is None else [int(s) for s in seeds]
    out: list = list(sets)
    info: list[dict] = [{"loss_before": float("nan"), "loss_after": float("nan"), "kept_start": True} for _ in sets]
    todo = [i for i, cs in enumerate(sets) if len(cs) > 0]
    if steps == 0 or not todo:
        return out, info
    bar = tqdm(total=len(todo) * steps, desc="refine", disable=not progress, unit="step")
    for start in range(0, len(todo), batch_size):
        chunk = todo[start:start + batch_size]
        vols = [None if volumes is None else volumes[i] for i in chunk]
        refined, losses = _refine_batch([sets[i] for i in chunk], [surfaces[i] for i in chunk], vols, cfg, steps,
                                        lr, [seeds[i] for i in chunk], samples_per_cuboid, dtype, bar)
        for i, cs, inf in zip(chunk, refined, losses):
            out[i], info[i] = cs, inf
    bar.close()
    return out, info


def cosine_factor(k: int, steps: int) -> float:
    """The learning rate of step k (0-based) of `steps`, as a factor of the initial one: cosine from 1 to 1/10."""
    return 0.1 + 0.9 * 0.5 * (1 + math.cos(math.pi * k / steps))


class Adam:
    """Adam (Kingma & Ba 2015) with torch.optim.Adam's defaults (betas 0.9 / 0.999, eps 1e-8), the same arithmetic in
    the same order as torch's CPU implementation, so the steps are identical (a test compares them).
    DECISION: written out here because the first torch.optim.Adam of a process imports torch._dynamo, about 1.9 s of
    one core: more than a third of `abstract --refine`'s budget for one mesh (evidence: benchmarks/bench_eval.py)."""

    def __init__(self, params: list[Tensor], betas: tuple[float, float] = (0.9, 0.999), eps: float = 1e-8):
        self.params, self.betas, self.eps, self.k = list(params), betas, eps, 0
        self.m = [torch.zeros_like(p) for p in self.params]  # first moments
        self.v = [torch.zeros_like(p) for p in self.params]  # second moments

    def zero_grad(self) -> None:
        for p in self.params:
            p.grad = None

    @torch.no_grad()
    def step(self, lr: float) -> None:
        b1, b2 = self.betas
        self.k += 1
        bias1, bias2 = 1 - b1 ** float(self.k), 1 - b2 ** float(self.k)
        for p, m, v in zip(self.params, self.m, self.v):
            g = p.grad
            m.lerp_(g, 1 - b1)
            v.mul_(b2).addcmul_(g, g, value=1 - b2)
            p.addcdiv_(m, (v.sqrt() / bias2**0.5).add_(self.eps), value=-(lr / bias1))


def _refine_batch(sets, surfaces, volumes, cfg, steps, lr, seeds, J, dtype, bar):
    B = len(sets)
    counts = [len(cs) for cs in sets]
    M = max(counts)
    r = torch.zeros(B, M, 4, dtype=dtype)
    t = torch.zeros(B, M, 3, dtype=dtype)
    u = torch.zeros(B, M, 3, dtype=dtype)
    r[..., 0] = 1.0
    gamma = torch.zeros(B, M, dtype=dtype)
    for b, cs in enumerate(sets):
        k = counts[b]
        r[b, :k] = torch.as_tensor(cs.rotation, dtype=dtype)
        t[b, :k] = torch.as_tensor(cs.translation, dtype=dtype)
        u[b, :k] = torch.as_tensor(np.log(np.maximum(cs.half_size, 1e-6)), dtype=dtype)
        t[b, k:] = t[b, 0]
        u[b, k:] = math.log(1e-3)
        gamma[b, :k] = 1.0
    P = POOL_POINTS
    surf = torch.as_tensor(np.stack([_pool(p, P, s) for p, s in zip(surfaces, seeds)]), dtype=dtype)
    has_vol = [v is not None and len(v) > 0 for v in volumes]
    vol = vol_w = None
    if any(has_vol):
        vol = torch.as_tensor(np.stack([
            _pool(v, P, s) if h else _pool(p, P, s)
            for v, p, s, h in zip(volumes, surfaces, seeds, has_vol)
        ]), dtype=dtype)
        vol_w = torch.tensor(has_vol, dtype=dtype)
    params = [r.requires_grad_(), t.requires_grad_(), u.requires_grad_()]
    opt = Adam(params)
    gens = [torch.Generator().manual_seed(int(s)) for s in seeds]

    from scipy.spatial import cKDTree

    trees = {"surf": [cKDTree(x) for x in surf.double().numpy()]}
    if vol is not None:
        trees["vol"] = [cKDTree(x) for x in vol.double().numpy()]

    def objective(generators, subset=(cfg.num_points, cfg.num_volume_points)):
        return refine_objective(r, t, u.exp(), gamma, surf, vol, cfg, J, generators, counts, vol_w, trees, subset)

    def measure() -> list[float]:  # on every point of the pool, with the same samples before and after
        with torch.no_grad():
            fixed = [torch.Generator().manual_seed(int(s) + 1) for s in seeds]
            return objective(fixed, subset=None).tolist()

    before = measure()
    for k in range(steps):
        opt.zero_grad()
        objective(gens).sum().backward()
        opt.step(lr * cosine_factor(k, steps))
        with torch.no_grad():
            r.copy_(geometry.normalize_quaternion(r))
        bar.update(B)
    after = measure()
    rot = geometry.normalize_quaternion(r.detach()).double().numpy()
    trans = t.detach().double().numpy()
    half = u.detach().exp().double().numpy()
    # DECISION: refinement never hands back a shape it made worse on its own objective. With a budget of a few steps
    # the first Adam steps (about lr in every parameter) can move a prediction that already fits well off its parts:
    # on the shipped chair network 10 steps raised one test chair's loss from 0.0327 to 0.0351.
    out, info = [], []
    for b, cs in enumerate(sets):
        k = counts[b]
        if not after[b] < before[b]:
            out.append(cs)
            info.append({"loss_before": before[b], "loss_after": before[b], "kept_start": True})
            continue
        out.append(dataclasses.replace(cs, rotation=rot[b, :k], translation=trans[b, :k], half_size=half[b, :k],
                                       existence=cs.existence.copy(), index=cs.index.copy(),
                                       ancestors=list(cs.ancestors)))
        info.append({"loss_before": before[b], "loss_after": after[b], "kept_start": False})
    return out, info


# -------------------------------------------------------------------------------------------------
def part_changes(before, after, points, labels, min_share: float = 0.01) -> dict:
    """How often a refined cuboid ends on another part than it started.

    before / after: the cuboids before and after refinement, matched by global index (a cuboid the structure moves
    removed or re-seated, under a fresh index, has no match: it counts as changed); points (N, 3)
    the shape's surface points, labels (N,) their part ids (-1 unknown). Each cuboid's part is the
    majority label of the points nearest to it (nearest cuboid by distance to its surface, as
    diagnostics.summarize_prediction counts). Only cuboids that cover a part before refinement count: nearest
    to at least `min_share` of the points (the surplus rule of abstraction.py).
    -> {"cuboids": how many counted, "changed": of those, how many have another part (or none) after}.
    """
    def parts(cs) -> tuple[list, np.ndarray]:
        if len(cs) == 0:
            return [], np.zeros(0)
        nearest = cs.nearest_cuboid(points)
        lab = np.asarray(labels)
        out = []
        for m in range(len(cs)):
            mine = lab[(nearest == m) & (lab >= 0)]
            out.append(int(np.bincount(mine).argmax()) if len(mine) else None)
        return out, np.bincount(nearest, minlength=len(cs)) / max(1, len(nearest))

    (a, share), (b, _) = parts(before), parts(after)
    after_part = {int(i): p for i, p in zip(after.index, b)}
    started = [i for i, p in enumerate(a) if p is not None and share[i] >= min_share]
    return {"cuboids": len(started),
            "changed": sum(1 for i in started if after_part.get(int(before.index[i]), -1) != a[i])}


# -------------------------------------------------------------------------------------------------
# Structure moves: what gradient steps cannot do (a cuboid in the air cannot slide onto a missing leg)
# DECISION: a cuboid is spare when it is stray, or when fewer than SPARE_SHARE of the shape's surface points are
# covered by it alone (within MOVE_RADIUS of it and of no other) and as few have it as their nearest
# cuboid: a box floating beside the shape, a speck, a box inside another. A cuboid that is the nearest of a part's
# points stays (the points' part follows their nearest cuboid in co-segmentation: evidence in docs/results.md).
SPARE_SHARE = 0.01
# DECISION: an uncovered cluster (surface points farther than MOVE_RADIUS from every cuboid, linked within
# CLUSTER_LINK) earns a cuboid when it holds at least MIN_CLUSTER_SHARE of the surface points: the 1 % of a speck.
CLUSTER_LINK = 0.04
MIN_CLUSTER_SHARE = 0.01
MIN_HALF = 0.005  # a re-seated cuboid's smallest half size (a cluster on one face has a flat box)


def max_cuboids(cfg, category: str | None, kept: int) -> int:
    """The most cuboids the structure moves may leave on one shape: 2 kappa_min of the category (the count the
    shipped networks start their schedule from, kappa_max = 2 kappa_min), or the network's count if larger.
    DECISION: for a single mesh the count follows the shape: one cuboid per uncovered part, up to this cap."""
    return max(2 * cfg.kappa_min_for(category), kept)


def _covered(cs, points: np.ndarray, radius: float) -> np.ndarray:
    """(N, M) bool: point n lies within `radius` of solid cuboid m."""
    r, t, s = cs.tensors(torch.float64)
    d = geometry._point_cuboid_distance(torch.as_tensor(points, dtype=torch.float64)[None], r, t, s, solid=True)
    return d[0].numpy() <= radius


def spare_cuboids(cs, points: np.ndarray, radius: float, share: float = SPARE_SHARE) -> list[int]:
    """Positions of the cuboids that can go without changing what covers `share` of the points: a cuboid is spare
    while fewer than `share` of the points are covered by it alone (within `radius`) and fewer than `share` have it
    as their nearest cuboid (the surplus rule of abstraction.py). Removed one at a time (fewest points alone first,
    ties: the smaller volume), the others counted again after each removal, so of two copies of a box one stays.
    At least one cuboid stays."""
    cov = _covered(cs, points, radius)  # (N, M)
    r, t, s = cs.tensors(torch.float64)
    dist = geometry._point_cuboid_distance(torch.as_tensor(points, dtype=torch.float64)[None], r, t, s)[0].numpy()
    alive = list(range(len(cs)))
    volume = np.prod(cs.half_size, axis=1)
    spare = []
    while len(alive) > 1:
        c = cov[:, alive]
        alone = (c & (c.sum(1, keepdims=True) == 1)).sum(0)  # points covered by this cuboid only
        nearest = np.bincount(dist[:, alive].argmin(1), minlength=len(alive))  # points it is nearest to
        free = [j for j in range(len(alive)) if alone[j] < share * len(points) and nearest[j] < share * len(points)]
        if not free:
            break
        k = min(free, key=lambda j: (alone[j], volume[alive[j]]))
        spare.append(alive.pop(k))
    return spare


def uncovered_clusters(cs, points: np.ndarray, radius: float, link: float = CLUSTER_LINK,
                       min_share: float = MIN_CLUSTER_SHARE) -> list[np.ndarray]:
    """The clusters of points farther than `radius` from every cuboid: connected components of the graph that links
    points within `link`, largest first, those with at least min_share of the points. -> list of (n_k, 3)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    from fine2coarse.metrics import cuboid_distances

    lone = points[cuboid_distances(points, cs, solid=True) > radius]  # every point when there is no cuboid
    if len(lone) < max(2, min_share * len(points)):
        return []
    pairs = cKDTree(lone).query_pairs(link, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(lone),) * 2)
    _, label = connected_components(graph, directed=False)
    sizes = np.bincount(label)
    order = [k for k in np.argsort(-sizes, kind="stable") if sizes[k] >= min_share * len(points)]
    return [lone[label == k] for k in order]


def cluster_box(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(rotation (4,), translation (3,), half_size (3,)): a cluster's oriented box (the k-means baseline's, the
    smaller of its PCA-frame and axis-aligned boxes), no thinner than MIN_HALF."""
    from fine2coarse.baselines import _obb

    r, t, s = _obb(points)
    return r, t, np.maximum(s, MIN_HALF)


# DECISION: a cuboid is split in two when a split of the points nearest to it fits them better by SPLIT_GAIN of F-score
# at metrics.FSCORE_TAU (_local_fscore): a box swallowing a shelf's boards or a bed's headboard, a box spanning two
# parts (its faces in the air between them). The candidates: a 2-means split (each half boxed by cluster_box) and
# planes across each of the box's axes at SPLIT_QUANTILES of the points (each side boxed tight in the box's frame);
# the pieces are split again while that holds, within the cap. SPLIT_GAIN 0.05 rather than 0.03: fewer cuboids for
# the same F-score within 0.01 (evidence: docs/results.md#structure-floating-cuboids-and-missing-parts).
SPLIT_GAIN = 0.05
SPLIT_QUANTILES = (0.25, 0.5, 0.75)


_GRID = (np.arange(8) + 0.5) / 4 - 1  # 8 x 8 cell centres on each face of the unit box [-1, 1]^3, for _local_fscore


def _box_frame(box) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    q, t, h = box
    w, x, y, z = np.asarray(q, np.float64) / np.linalg.norm(q)  # geometry.quaternion_to_matrix, in numpy
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                  [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                  [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])  # local -> world
    return R, np.asarray(t, np.float64), np.asarray(h, np.float64)


def _local_fscore(boxes: list, own: np.ndarray, tree, tau: float) -> float:
    """F-score at tau of the boxes [(rotation, translation, half_size), ...] on one part: precision of points spread
    evenly over their faces (area-weighted) against the whole shape (tree: a cKDTree of its points), recall of the
    part's points `own` (n, 3) against the boxes' surfaces (exact distance)."""
    u, v = (x.ravel() for x in np.meshgrid(_GRID, _GRID, indexing="ij"))
    samples, weights, near = [], [], np.full(len(own), np.inf)
    for box in boxes:
        R, t, h = _box_frame(box)
        for axis in range(3):
            a, b = [k for k in range(3) if k != axis]
            for sign in (-1.0, 1.0):
                face = np.empty((len(u), 3))
                face[:, axis], face[:, a], face[:, b] = sign * h[axis], u * h[a], v * h[b]
                samples.append(face @ R.T + t)
                weights.append(np.full(len(u), 4 * h[a] * h[b] / len(u)))
        q = np.abs((own - t) @ R)  # |local coordinates|
        outside = np.linalg.norm(np.maximum(q - h, 0), axis=1)
        near = np.minimum(near, np.where(outside > 0, outside, np.min(h - q, axis=1)))
    w = np.concatenate(weights)
    p = float(np.sum(w * (tree.query(np.concatenate(samples), k=1)[0] <= tau)) / max(np.sum(w), 1e-30))
    r = float(np.mean(near <= tau))
    return 0.0 if p + r == 0 else 2 * p * r / (p + r)


def _plane_splits(box, pts: np.ndarray, min_points: int) -> list:
    """Splits of a box's points by planes across each of its axes (at SPLIT_QUANTILES of the points' coordinates),
    each side boxed tight in the box's frame. -> [(halves, boxes)], halves[0] the larger side."""
    R, t, _ = _box_frame(box)
    q = box[0]
    local = (pts - t) @ R
    out = []
    for axis in range(3):
        for cut in np.unique(np.quantile(local[:, axis], SPLIT_QUANTILES)):
            side = local[:, axis] <= cut
            if min(side.sum(), (~side).sum()) < min_points:
                continue
            parts = sorted([side, ~side], key=lambda x: -x.sum())
            boxes = []
            for sel in parts:
                lo, hi = local[sel].min(0), local[sel].max(0)
                boxes.append((np.asarray(q, np.float64), t + R @ ((lo + hi) / 2), np.maximum((hi - lo) / 2, MIN_HALF)))
            out.append(([pts[sel] for sel in parts], boxes))
    return out


def split_moves(cs, points: np.ndarray, min_points: int, budget: int) -> dict[int, list]:
    """The cuboids to split and their pieces: {position: [box, box, ...]}, each box (rotation, translation,
    half_size), the first one with the most points. At most `budget` new cuboids in all; each piece holds at least
    min_points of the points nearest to its cuboid."""
    from scipy.cluster.vq import kmeans2
    from scipy.spatial import cKDTree

    from fine2coarse.metrics import FSCORE_TAU

    if len(cs) == 0 or budget <= 0:
        return {}
    tree = cKDTree(points)
    r, t, s = cs.tensors(torch.float64)
    nearest = geometry._point_cuboid_distance(torch.as_tensor(points)[None], r, t, s)[0].argmin(1).numpy()
    out: dict[int, list] = {}
    for m in np.argsort(-np.bincount(nearest, minlength=len(cs)), kind="stable"):
        own = points[nearest == m]
        pieces = [((cs.rotation[m], cs.translation[m], cs.half_size[m]), own)]
        k = 0
        while k < len(pieces) and budget > 0:
            box, pts = pieces[k]
            if len(pts) < 2 * min_points:
                k += 1
                continue
            whole = _local_fscore([box], pts, tree, FSCORE_TAU)
            if whole > 1 - SPLIT_GAIN:  # no split can gain enough
                k += 1
                continue
            options = _plane_splits(box, pts, min_points)
            _, label = kmeans2(pts, 2, seed=np.random.default_rng(int(m) * 7919 + k), minit="++")
            halves = [pts[label == j] for j in np.argsort(-np.bincount(label, minlength=2), kind="stable")]
            if len(halves[1]) >= min_points:
                options.append((halves, [cluster_box(h) for h in halves]))
            if not options:
                k += 1
                continue
            scores = [_local_fscore(b, pts, tree, FSCORE_TAU) for _, b in options]
            best = int(np.argmax(scores))
            if scores[best] < whole + SPLIT_GAIN:
                k += 1
                continue
            halves, boxes = options[best]
            pieces[k:k + 1] = [(boxes[0], halves[0]), (boxes[1], halves[1])]
            budget -= 1
        if len(pieces) > 1:
            out[int(m)] = [b for b, _ in pieces]
    return out


# DECISION: the moves look for uncovered clusters and spare cuboids at MOVE_RADIUS = metrics.FSCORE_TAU from the solid
# cuboids, closer than the uncovered metric's 0.03: the parts the F-score misses get a box too (evidence:
# docs/results.md#structure-floating-cuboids-and-missing-parts).
MOVE_RADIUS = 0.02


def restructure(cs, points: np.ndarray, cap: int, first_index: int, radius: float = MOVE_RADIUS):
    """One round of structure moves on one shape. -> (new CuboidSet, {"reseated", "added", "split", "removed"}).

    points (N, 3): the shape's surface points. The spare cuboids are the stray ones (metrics.stray_cuboids) and
    those spare_cuboids finds among the rest. While an uncovered cluster remains (largest first), a spare cuboid
    is re-seated on it (it starts as the cluster's box), or, when none is spare and fewer than `cap` cuboids stand,
    a cuboid is added for it. Then the cuboids that fit their points loosely are split (split_moves): the first
    piece stays in the cuboid's place, each other piece takes a spare cuboid (counted re-seated) or a new place
    under the cap (counted added). The spare cuboids left over are removed. A re-seated or added cuboid takes a
    fresh global index first_index, first_index + 1, ... (no latent predicted it: its index and its ancestor bit
    1 << index mean "placed by refinement", so co-segmentation votes for it apart from every network cuboid); a
    split-off piece takes a fresh index too but keeps the ancestors of the cuboid it was cut from (it covers a piece
    of that part, and co-segmentation gives it that part's label).
    """
    from fine2coarse.metrics import stray_cuboids

    points = np.asarray(points, dtype=np.float64)
    # a stray cuboid (its surface mostly away from the shape) goes first, whatever it covers: the points it covered
    # alone join the uncovered clusters, each of which gets a box of its own (a bar across two legs: two legs)
    stray = [int(m) for m in np.flatnonzero(stray_cuboids(cs, points))] if len(cs) > 1 else []
    rest = [m for m in range(len(cs)) if m not in stray]
    spare = stray + [rest[k] for k in spare_cuboids(cs.subset(rest), points, radius)] if rest else stray
    keep = [m for m in range(len(cs)) if m not in spare]
    base = cs.subset(keep)
    rows = {k: list(getattr(base, k)) for k in ("rotation", "translation", "half_size", "existence", "index")}
    ancestors = list(base.ancestors)
    moves = {"reseated": 0, "added": 0, "split": 0, "removed": 0}
    fresh = int(first_index)
    for cluster in uncovered_clusters(base, points, radius):
        if spare:
            spare.pop(0)
            moves["reseated"] += 1
        elif len(rows["index"]) < cap:
            moves["added"] += 1
        else:
            break
        r, t, s = cluster_box(cluster)
        for k, v in zip(("rotation", "translation", "half_size", "existence", "index"), (r, t, s, 1.0, fresh)):
            rows[k].append(v)
        ancestors.append(1 << fresh)
        fresh += 1
    standing = dataclasses.replace(base, **{k: np.array(v) for k, v in rows.items()},
                                   ancestors=[0] * len(rows["index"]))  # what stands now, placed boxes included
    budget = len(spare) + max(0, cap - len(rows["index"]))
    for m, pieces in split_moves(standing, points, int(MIN_CLUSTER_SHARE * len(points)), budget).items():
        for k, v in zip(("rotation", "translation", "half_size"), pieces[0]):
            rows[k][m] = v
        for box in pieces[1:]:
            if spare:
                spare.pop(0)
                moves["reseated"] += 1
            else:
                moves["added"] += 1
            for k, v in zip(("rotation", "translation", "half_size", "existence", "index"), (*box, 1.0, fresh)):
                rows[k].append(v)
            ancestors.append(ancestors[m])  # a piece of what the cuboid covered: its co-segmentation key
            fresh += 1
        moves["split"] += len(pieces) - 1
    moves["removed"] = len(spare)
    out = dataclasses.replace(base, **{k: np.array(v) for k, v in rows.items()}, ancestors=ancestors)
    return out, moves


# DECISION: gradient steps first, then the moves, then half as many steps for the shapes the moves changed, at most
# MOVE_ROUNDS times; a shape the moves leave alone costs what refinement alone costs.
MOVE_ROUNDS = 2


def refine_with_moves(sets: list, surfaces: list, volumes: list | None, cfg, steps: int = DEFAULT_STEPS,
                      lr: float = LR, seeds: list[int] | None = None, caps: list[int] | None = None,
                      first_index: int = 0, batch_size: int = BATCH, progress: bool = False,
                      moves: bool = True) -> tuple[list, list[dict]]:
    """Refinement with structure moves, the one pipeline of every command (abstraction.abstract_batch).

        refine (steps) -> [restructure -> refine (steps // 2) on the shapes it changed] x MOVE_ROUNDS
        -> remove the cuboids left spare

    The moves see the pool refinement fits (POOL_POINTS of each shape's surface points, seeded as there).
    caps: the most cuboids per shape (max_cuboids; default: no cuboid added, only re-seated). first_index: the
    first fresh global index (the checkpoint's kappa_max). moves=False: refinement alone.
    info per shape: refine_cuboid_sets' and "moves": {"reseated", "added", "split", "removed"}.
    """
    out, info = refine_cuboid_sets(sets, surfaces, volumes, cfg, steps, lr, seeds, batch_size=batch_size,
                                   progress=progress)
    if not moves or steps == 0:
        return out, info
    from fine2coarse.metrics import UNCOVERED_DISTANCE

    seeds = [0] * len(sets) if seeds is None else [int(s) for s in seeds]
    caps = [len(cs) for cs in sets] if caps is None else list(caps)
    pools = [_pool(p, POOL_POINTS, s).astype(np.float64) for p, s in zip(surfaces, seeds)]
    totals = [{"reseated": 0, "added": 0, "split": 0, "removed": 0} for _ in sets]
    fresh = [int(first_index)] * len(sets)
    todo = [i for i, cs in enumerate(out) if len(cs)]
    for _ in range(MOVE_ROUNDS):
        changed = []
        for i in todo:
            cs, mv = restructure(out[i], pools[i], caps[i], fresh[i])
            if mv["reseated"] or mv["added"] or mv["split"]:
                changed.append(i)
            if mv["reseated"] or mv["added"] or mv["split"] or mv["removed"]:
                out[i] = cs
                fresh[i] += mv["reseated"] + mv["added"]
                totals[i] = {k: totals[i][k] + mv[k] for k in mv}
        if not changed:
            break
        again, inf2 = refine_cuboid_sets([out[i] for i in changed], [surfaces[i] for i in changed],
                                         None if volumes is None else [volumes[i] for i in changed], cfg,
                                         max(1, steps // 2), lr, [seeds[i] for i in changed],
                                         batch_size=batch_size, progress=progress)
        for i, cs, x in zip(changed, again, inf2):
            out[i] = cs
            info[i]["loss_after"] = x["loss_after"]
        todo = changed
    for i, cs in enumerate(out):  # what the last round's steps left spare (at the uncovered metric's distance) goes
        spare = spare_cuboids(cs, pools[i], UNCOVERED_DISTANCE) if len(cs) > 1 else []
        if spare:
            out[i] = cs.subset([m for m in range(len(cs)) if m not in spare])
            totals[i]["removed"] += len(spare)
    for i in range(len(sets)):
        info[i]["moves"] = totals[i]
    return out, info
