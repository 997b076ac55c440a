"""Downstream-task speed: seconds per shape for partial symmetry detection (pairwise ICP with
reflections) against the number of surface points and cuboids, for co-segmentation voting and label
transfer, and for clustering / retrieval of a collection.

Shapes are procedural chairs and airplanes with one box per part piece (the reference abstraction of
fine2coarse.downstream.part_boxes), so the cost reflects real part sizes. Timings are medians of
`repeats` runs on this machine's threads.
"""

from __future__ import annotations

import time

from timing import median_seconds


def _reference(category, index, points):
    from fine2coarse.data.generators import generate_shape
    from fine2coarse.downstream.part_boxes import mesh_part_cuboids, piece_names, rank_index

    sh = generate_shape(category, 0, index)
    pts, labels, pieces, cub = mesh_part_cuboids(sh.vertices, sh.faces, sh.face_labels, points, seed=index)
    names = piece_names(labels, pieces, cub, sh.part_names)
    cub.index = rank_index(cub, names, sh.part_names)
    return pts, labels, list(sh.part_names), cub, sh.subtype


def run(quick: bool = False) -> dict:
    from fine2coarse.config import Config
    from fine2coarse.downstream import clustering, cosegmentation, retrieval, symmetry

    cfg = Config()
    repeats = 1 if quick else 3
    out: dict = {"symmetry": []}
    for category, index in (("chair", 0), ("airplane", 0)):
        for points in ((4096,) if quick else (4096, 16384)):
            pts, _, _, cub, _ = _reference(category, index, points)
            M = len(cub)
            sec = median_seconds(lambda: symmetry.detect_symmetries(
                pts, cub, cfg.symmetry_threshold_for(category), cfg.eps_size, cfg.symmetry_frame_scale), repeats)
            out["symmetry"].append({"category": category, "points": points, "cuboids": M, "pairs": M * (M - 1) // 2,
                                    "seconds_per_shape": round(sec, 3),
                                    "ms_per_pair": round(1000 * sec / max(1, M * (M - 1) // 2), 2)})
    n = 6 if quick else 20
    shapes = []
    for i in range(n):
        pts, labels, names, cub, _ = _reference("chair", i, 4096)
        shapes.append(cosegmentation.LabelledShape(pts, labels, names, cub, f"chair_{i}"))
    train, test = shapes[: int(0.8 * n)], shapes[int(0.8 * n):]
    t0 = time.perf_counter()
    mapping = cosegmentation.vote_index_labels(train)
    vote = time.perf_counter() - t0
    t0 = time.perf_counter()
    cosegmentation.evaluate(mapping, test)
    transfer = time.perf_counter() - t0
    out["cosegmentation"] = {"points_per_shape": 4096, "vote_seconds_per_shape": round(vote / len(train), 4),
                             "transfer_and_score_seconds_per_shape": round(transfer / len(test), 4)}
    sets = [s.cuboids for s in shapes]
    out["clustering"] = {"shapes": n, "kmeans_k5_seconds": round(median_seconds(
        lambda: clustering.cluster_shapes(sets, k=min(5, n)), repeats), 3)}
    out["retrieval"] = {"shapes": n, "top5_all_queries_seconds": round(median_seconds(
        lambda: retrieval.retrieve(sets, k=5), repeats), 4)}
    return out
