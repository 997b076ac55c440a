"""Why merging does or does not change an abstraction: each test shape's largest pair ratio V^ratio.

    python scripts/merge_ratios.py [--checkpoints data_samples/checkpoints] [--data data_samples/shapes]

For every category with a checkpoint, every test shape's kept cuboids (fine2coarse.abstraction, surplus
discarded unless --keep-surplus) and the largest V^ratio over their pairs (the ratio of the first greedy
merge, cuboids enlarged by eps_size), once with the minimal box (fine2coarse.merge, what merging uses) and
once with the box in the pair's own and PCA frames (geometry.cuboids_bounding_box, what it used before).
A shape merges at theta_merge exactly when its largest ratio exceeds it. Prints one line per category.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch


def largest_ratios(kept, eps: float) -> tuple[float, float]:
    from fine2coarse.geometry import cuboids_bounding_box, volume
    from fine2coarse.merge import merge_trace

    if len(kept) < 2:
        return float("nan"), float("nan")
    new = merge_trace(kept, 0.0, eps).steps[0].ratio
    r, t, s = (torch.as_tensor(a, dtype=torch.float64) for a in (kept.rotation, kept.translation, kept.half_size))
    iu = torch.triu_indices(len(kept), len(kept), 1).T
    big = s.clamp_min(1e-6) + eps
    r2, t2, s2 = (torch.stack([x[iu[:, 0]], x[iu[:, 1]]], 1) for x in (r, t, big))
    _, _, bb = cuboids_bounding_box(r2, t2, s2)
    old = float((volume(s2).sum(1) / volume(bb)).max())
    return new, old


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkpoints", default="data_samples/checkpoints")
    ap.add_argument("--data", default="data_samples/shapes")
    ap.add_argument("--keep-surplus", action="store_true")
    args = ap.parse_args()
    from fine2coarse.abstraction import abstract_dataset
    from fine2coarse.checkpoints import load_model
    from fine2coarse.config import CATEGORIES

    for cat in CATEGORIES:
        path = Path(args.checkpoints) / f"{cat}.pt"
        if not path.is_file():
            continue
        model, cfg, _ = load_model(path)
        items, _ = abstract_dataset(model, cfg, args.data, split="test", category=cat, progress=False,
                                    merge_threshold=0, keep_surplus=args.keep_surplus)
        ratios = np.array([largest_ratios(ab.kept, cfg.eps_size) for _, _, ab in items])
        theta = cfg.merge_threshold_for(cat)
        print(f"{cat}: theta_merge {theta}; largest V_ratio per test shape, minimal box: "
              f"{' '.join(f'{x:.3f}' for x in ratios[:, 0])}; candidate frames: "
              f"{' '.join(f'{x:.3f}' for x in ratios[:, 1])}; shapes that merge at theta_merge: "
              f"{int((ratios[:, 0] > theta).sum())} of {len(ratios)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
