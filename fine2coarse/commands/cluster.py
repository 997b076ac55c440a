"""`fine2coarse cluster`: k-means clustering of shapes on their cuboid parameters.

    fine2coarse cluster --checkpoint CKPT --data DATASET --out clusters.json [--k 5] [--split test]
                        [--picture clusters.png] [--seed S]

The feature of a shape is gamma * [r, t, s] over the global cuboid slots of the unmerged prediction
(fine2coarse/downstream/clustering.py). Writes {"category", "k", "slots", "shapes": [{"source", "subtype",
"cluster"}], "clusters": [[source, ...], ...], "purity", "adjusted_rand", "nmi"}, the last three
against the shapes' sub-types where the dataset records them (null otherwise).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from fine2coarse.commands import add_abstraction_options, output_file, positive_int, seed_int


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--checkpoint", required=True, metavar="CKPT", help="a trained checkpoint")
    p.add_argument("--data", required=True, metavar="DATASET", help="a prepared dataset")
    p.add_argument("--out", required=True, metavar="JSON", help="where to write the clusters")
    p.add_argument("--k", type=positive_int, default=5, help="number of clusters (default: 5, as the paper)")
    p.add_argument("--split", choices=("train", "test"), help="only this split (default: all shapes)")
    p.add_argument("--category", help="the category (default: the checkpoint's)")
    p.add_argument("--picture", metavar="PNG", help="also render a grid of shapes per cluster")
    p.add_argument("--per-cluster", type=positive_int, default=4, help="shapes per cluster in the picture (default: 4)")
    p.add_argument("--seed", type=seed_int, default=0, help="seed of k-means and the point subsets (default: 0)")
    add_abstraction_options(p)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from fine2coarse.downstream.clustering import cluster_shapes
    from fine2coarse.downstream.collection import predict_dataset
    from fine2coarse.files import write_json

    inputs = [("--data", args.data), ("--checkpoint", args.checkpoint)]
    output_file(args.out, "--out", inputs)
    if args.picture:
        output_file(args.picture, "--picture", inputs)
    pred, cfg, meta = predict_dataset(args.checkpoint, args.data, split=args.split, category=args.category,
                                      seed=args.seed, device=args.device, progress=not args.no_progress,
                                      refine_steps=args.refine, keep_surplus=args.keep_surplus)
    for s in pred.skipped:  # one bad shape file never stops the collection
        print(f"cluster: skipped {s['source']}: {s['reason']}")
    if not pred.shapes:
        raise ValueError(f"{args.data}: no shape could be read ({len(pred.skipped)} skipped, reasons above)")
    sets = [s.active for s in pred.shapes]
    res = cluster_shapes(sets, k=args.k, subtypes=[s.subtype for s in pred.shapes], seed=args.seed)
    out = {"category": args.category or meta.get("category"), "checkpoint": str(args.checkpoint), **res.to_dict(),
           "skipped": pred.skipped}
    write_json(Path(args.out), out)
    sizes = [len(m) for m in res.members()]
    print(f"cluster: {len(sets)} shapes into k={args.k} clusters of sizes {sizes}")
    if res.purity is not None:
        print(f"    purity {res.purity:.3f}  adjusted Rand {res.adjusted_rand:.3f}  NMI {res.nmi:.3f} "
              "(against sub-types)")
    if args.picture:
        from fine2coarse.downstream.pictures import cluster_grid
        from fine2coarse.vis import save_png

        pl = cluster_grid([s.merged for s in pred.shapes], res.clusters, per_cluster=args.per_cluster, off_screen=True)
        save_png(pl, args.picture)
        pl.close()
        print(f"wrote {args.picture}")
    print(f"wrote {args.out}")
    return 0
