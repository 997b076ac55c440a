"""Evaluation speed: seconds per shape for the 128³ IoU and the 2048↔2048 Chamfer distance, k-means
boxes, and greedy merging against the number of cuboids M (the first round scores M(M-1)/2 pairs, each
with a minimal-volume box of 16 corners): `merge_ms_8` / `merge_ms_32` are one merge at θ_merge = 1.0 of
8 / 32 cuboids (the live slider replays a merge trace recorded once), `merge_trace_ms_*` the whole sweep
down to θ = 0.5. Test-time refinement: seconds per shape of `refine_cuboid_sets` (16 shapes of 8 cuboids
batched, 4096 + 4096 points each, as prepared shapes have, drawn 1024 + 1024 per step as on the cpu preset;
per 100 steps), and of `refine_with_moves` at its default steps on tables missing three legs beside a
floating stick (the structure moves re-seat it and add two).

Shapes are random rotated cuboid sets in the normalised cube (the cost depends on the cuboids' size and
number, not on where they come from). Timings are the median of `repeats` runs on this machine's
threads (torch.get_num_threads()).
"""

from __future__ import annotations

import numpy as np
import torch
from timing import median_seconds


def _random_set(M: int, seed: int, size=(0.02, 0.12)):
    from fine2coarse.cuboids import CuboidSet

    rng = np.random.default_rng(seed)
    q = rng.normal(size=(M, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return CuboidSet(q, rng.uniform(-0.3, 0.3, (M, 3)), rng.uniform(*size, (M, 3)), np.ones(M), np.arange(M))




def _refine_seconds(quick: bool) -> dict:
    from fine2coarse.config import preset
    from fine2coarse.metrics import sample_cuboid_surfaces
    from fine2coarse.refine import POOL_POINTS, refine_cuboid_sets

    cfg = preset("cpu")
    B, steps = (4, 20) if quick else (16, 100)
    sets, surfaces, volumes = [], [], []
    for b in range(B):
        gt = _random_set(8, 10 + b, size=(0.05, 0.2))
        # as many points as a prepared shape has (the refinement's pool)
        surfaces.append(sample_cuboid_surfaces(gt, POOL_POINTS, seed=b))
        volumes.append(np.random.default_rng(b).uniform(-0.3, 0.3, (POOL_POINTS, 3)))
        start = _random_set(8, 40 + b, size=(0.05, 0.2))
        sets.append(start)
    import time

    cpu = time.process_time()
    seconds = median_seconds(lambda: refine_cuboid_sets(sets, surfaces, volumes, cfg, steps=steps), 1)
    cpu = time.process_time() - cpu
    # wall clock, and this process's CPU time (what one free core would take, on a machine shared with others)
    return {"refine_s_per_shape_100_steps": round(seconds / B * 100 / steps, 3),
            "refine_cpu_s_per_shape_100_steps": round(cpu / B * 100 / steps, 3)}


def _table(seed: int):
    """Surface points (4096) and volume points (4100) of a four-legged table, and a start that misses three legs
    and floats a stick beside it
    (what the raw network does to real tables: the structure moves re-seat the stick and add the legs)."""
    from fine2coarse.cuboids import CuboidSet
    from fine2coarse.geometry import sample_volume
    from fine2coarse.metrics import sample_cuboid_surfaces

    rng = np.random.default_rng(seed)
    w, d, h = rng.uniform(0.2, 0.35), rng.uniform(0.15, 0.25), rng.uniform(0.15, 0.25)
    legs = [[x, -0.03, z] for x in (-w + 0.03, w - 0.03) for z in (-d + 0.03, d - 0.03)]
    table = CuboidSet.from_boxes(np.array([[0, h, 0]] + legs), np.array([[w, 0.03, d]] + [[0.02, h, 0.02]] * 4))
    start = CuboidSet.from_boxes(np.array([[0, h, 0], legs[0], [0, -0.2, d + 0.15]]),
                                 np.array([[w, 0.03, d], [0.02, h, 0.02], [0.2, 0.01, 0.01]]))
    r, t, sz = table.tensors(torch.float64)
    inside = sample_volume(r, t, sz, 820, generator=torch.Generator().manual_seed(seed))[0].reshape(-1, 3).numpy()
    return sample_cuboid_surfaces(table, 4096, seed=seed), inside, start


def _refine_moves_seconds(quick: bool) -> dict:
    """Seconds per shape of refine.refine_with_moves at the default steps on tables it must restructure."""
    import time

    from fine2coarse.config import preset
    from fine2coarse.refine import DEFAULT_STEPS, refine_with_moves

    cfg = preset("cpu")
    B, steps = (2, 20) if quick else (8, DEFAULT_STEPS)
    tables = [_table(b) for b in range(B)]
    cpu = time.process_time()
    seconds = median_seconds(lambda: refine_with_moves([t[2] for t in tables], [t[0] for t in tables],
                                                       [t[1] for t in tables], cfg, steps=steps, caps=[8] * B,
                                                       first_index=32), 1)
    cpu = time.process_time() - cpu
    return {f"refine_moves_s_per_shape_{steps}_steps": round(seconds / B, 3),
            f"refine_moves_cpu_s_per_shape_{steps}_steps": round(cpu / B, 3)}


def run(quick: bool = False) -> dict:
    from fine2coarse import grid
    from fine2coarse.baselines import kmeans_obb
    from fine2coarse.merge import merge_cuboids
    from fine2coarse.metrics import cuboid_chamfer, cuboid_iou, grid_occupancy, sample_cuboid_surfaces

    repeats = 2 if quick else 5
    out: dict = {"threads": torch.get_num_threads()}
    gt = _random_set(12, 1, size=(0.05, 0.2))
    shape = {
        "surface_points": sample_cuboid_surfaces(gt, 8192, seed=0),
        "volume_points": np.random.default_rng(0).uniform(-0.3, 0.3, (2048, 3)),
        "occupancy": grid.pack(grid_occupancy(gt)),
    }
    gt_bool = grid.unpack(shape["occupancy"])
    for M in (7, 10, 32) if quick else (7, 10, 32, 128):
        pred = _random_set(M, 2)
        out[f"iou_s_per_shape_M{M}"] = round(median_seconds(lambda: cuboid_iou(pred, gt_bool), repeats), 4)
        out[f"cd_s_per_shape_M{M}"] = round(
            median_seconds(lambda: cuboid_chamfer(pred, shape["surface_points"], seed=0), repeats), 4
        )
    out["kmeans_obb_s_per_shape_k7"] = round(median_seconds(lambda: kmeans_obb(shape, 7, seed=0), repeats), 4)
    for M in (8, 32):
        cs = _random_set(M, 4, size=(0.05, 0.15))
        out[f"merge_ms_{M}"] = round(1000 * median_seconds(lambda: merge_cuboids(cs, 1.0, 0.01), repeats), 1)
    out.update(_refine_seconds(quick))
    out.update(_refine_moves_seconds(quick))
    for M in (8, 16, 32, 64) if quick else (8, 16, 32, 64, 128):
        cs = _random_set(M, 3, size=(0.05, 0.15))
        # θ = 0.5 merges far down, so the loop runs many rounds as well as the first all-pairs scoring
        out[f"merge_s_M{M}"] = round(median_seconds(lambda: merge_cuboids(cs, 0.5, 0.01), repeats), 4)
        out[f"merge_rounds_M{M}"] = M - len(merge_cuboids(cs, 0.5, 0.01))
    return out


if __name__ == "__main__":
    import json

    print(json.dumps(run(quick=True), indent=1))
