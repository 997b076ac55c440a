"""Shape collections: shapes per second for `generate` (per category: build + union, and writing the
PLY + label sidecar) and for `prepare` with and without the 128³ occupancy, one process.

The variety corpus (fine2coarse.data.corpus): `corpus_<category>_generate_shapes_per_s` (building the
shapes only) and `corpus_<category>_shapes_per_s` (ProceduralCorpus items: build, prepare_arrays' cleaning,
normalisation and sampling of 2048 surface and 2048 volume points, as a training run reads them without
a cache), also at the cpu preset's 1024 + 1024 points (`..._cpu_preset_shapes_per_s`); one thread
(torch.set_num_threads(1); run with OMP_NUM_THREADS=1). `diversity_*`: how far apart the shapes of the
bundled collection and of the corpus are (see `diversity`).

Also reports the parts of one shape's preparation (occupancy grid, X_V sampling) and the winding-number
speed-up from splitting large triangles (`inside.winding_number(max_edge=...)`), and the size of one
prepared npz. Timings are wall-clock on this machine, single process, median of `repeats` where
repeated; they depend on what else the machine runs.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np
from timing import median_seconds


def run(quick: bool = False) -> dict:
    from fine2coarse import grid
    from fine2coarse.data.export import write_shape
    from fine2coarse.data.generators import CATEGORIES, generate_shape
    from fine2coarse.data.inside import occupancy_grid, winding_number
    from fine2coarse.data.normalize import normalize_vertices
    from fine2coarse.data.prepare import PrepareSettings, prepare

    n = 8 if quick else 40
    out: dict = {"shapes_per_category": n}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        write_shape(generate_shape("table", 0, 0), tmp / "warmup" / "t.ply")  # imports of the writers, untimed
        for cat in CATEGORIES:
            t0 = time.perf_counter()
            shapes = [generate_shape(cat, 0, i) for i in range(n)]
            t1 = time.perf_counter()
            for s in shapes:
                write_shape(s, tmp / "in" / cat / f"{cat}_{s.index:04d}.ply")
            t2 = time.perf_counter()
            out[f"generate_{cat}_shapes_per_s"] = round(n / (t1 - t0), 1)
            out[f"generate_and_write_{cat}_shapes_per_s"] = round(n / (t2 - t0), 1)
            out[f"{cat}_mean_faces"] = int(np.mean([len(s.faces) for s in shapes]))
        m = max(2, n // 4)  # shapes per category for prepare
        subset = tmp / "subset"
        for cat in CATEGORIES:
            for i in range(m):
                for suffix in (".ply", ".parts.json"):
                    src = tmp / "in" / cat / f"{cat}_{i:04d}{suffix}"
                    dst = subset / cat / src.name
                    dst.parent.mkdir(parents=True, exist_ok=True)
                    dst.write_bytes(src.read_bytes())
        for occ in (True, False):
            t0 = time.perf_counter()
            s = prepare(subset, tmp / f"ds_{occ}", PrepareSettings(occupancy=occ), progress=False)
            dt = time.perf_counter() - t0
            key = "with" if occ else "without"
            out[f"prepare_{key}_occupancy_shapes_per_s"] = round(s.ok / dt, 2)
            sizes = [f.stat().st_size for f in (tmp / f"ds_{occ}").rglob("*.npz")]
            out[f"npz_kib_{key}_occupancy_mean"] = round(float(np.mean(sizes)) / 1024, 1)
        out["prepare_shapes"] = 4 * m

        # the parts of one shape
        s = generate_shape("chair", 0, 0)
        V = normalize_vertices(s.vertices)[0]
        reps = 1 if quick else 3
        out["occupancy_128_chair_s"] = round(median_seconds(lambda: occupancy_grid(V, s.faces), reps), 3)
        Q = grid.grid_points(64, dtype=np.float64)
        t_split = median_seconds(lambda: winding_number(V, s.faces, Q), reps)
        t_plain = median_seconds(lambda: winding_number(V, s.faces, Q, max_edge=None), reps)
        out["winding_64cubed_chair_split_s"] = round(t_split, 3)
        out["winding_64cubed_chair_unsplit_s"] = round(t_plain, 3)
        out["winding_split_speedup"] = round(t_plain / t_split, 2)
    out.update(corpus(quick))
    out.update(diversity(quick))
    return out


def diversity(quick: bool = False) -> dict:
    """How far apart the shapes of a collection are: the mean distance from each of n shapes to its
    nearest other shape, on 8^3 histograms of 4000 surface samples in the normalised frame (L1, in
    [0, 2]), for the bundled collection's generator and for the variety corpus. Not a speed: a
    measurement of the corpus beside its cost."""
    from fine2coarse.data.generators import SUBTYPES, VARIETY_SUBTYPES, generate_shape, generate_variety_shape
    from fine2coarse.data.normalize import normalize_vertices
    from fine2coarse.data.sampling import sample_surface

    n = 24 if quick else 64
    out: dict = {"diversity_shapes": n}

    def nn_distance(shapes):
        feats = []
        for s in shapes:
            V = normalize_vertices(s.vertices)[0]
            P, _, _ = sample_surface(V, s.faces, 4000, np.random.default_rng(0))
            h, _ = np.histogramdd(P, bins=8, range=[(-0.5, 0.5)] * 3)
            feats.append(h.ravel() / len(P))
        X = np.array(feats)
        d = np.abs(X[:, None] - X[None]).sum(-1) + np.eye(len(X)) * 1e9
        return float(d.min(1).mean())

    for cat in SUBTYPES:
        out[f"diversity_{cat}_bundled_nn_l1"] = round(nn_distance(generate_shape(cat, 0, i) for i in range(n)), 3)
        corpus = (generate_variety_shape(cat, 0, i) for i in range(n))
        out[f"diversity_{cat}_corpus_nn_l1"] = round(nn_distance(corpus), 3)
        out[f"diversity_{cat}_subtypes"] = f"{len(SUBTYPES[cat])} -> {len(VARIETY_SUBTYPES[cat])}"
    return out


def corpus(quick: bool = False) -> dict:
    """Shapes per second of the variety corpus, per category, one thread."""
    import torch

    from fine2coarse.data.corpus import ProceduralCorpus
    from fine2coarse.data.generators import VARIETY_SUBTYPES, generate_variety_shape

    torch.set_num_threads(1)
    out: dict = {}
    for cat, subtypes in VARIETY_SUBTYPES.items():
        n = len(subtypes) if quick else 2 * len(subtypes)  # every sub-type once (quick) or twice
        generate_variety_shape(cat, 0, 0)  # imports, untimed
        t0 = time.perf_counter()
        faces = [len(generate_variety_shape(cat, 0, i).faces) for i in range(n)]
        out[f"corpus_{cat}_generate_shapes_per_s"] = round(n / (time.perf_counter() - t0), 1)
        out[f"corpus_{cat}_mean_faces"] = int(np.mean(faces))
        for key, pts in (("", 2048), ("_cpu_preset", 1024)):
            ds = ProceduralCorpus(cat, seed=0, length=n, num_surface_points=pts, num_volume_points=pts)
            t0 = time.perf_counter()
            for i in range(n):
                ds[i]
            out[f"corpus_{cat}{key}_shapes_per_s"] = round(n / (time.perf_counter() - t0), 2)
        out["corpus_shapes_per_category"] = n
    return out
