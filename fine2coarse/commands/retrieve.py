"""`fine2coarse retrieve`: nearest-neighbour retrieval of shapes on their cuboid parameters.

    fine2coarse retrieve --checkpoint CKPT --data DATASET --out retrieval.json [--top-k 5]
                         [--query SOURCE ...] [--picture retrieval.png]

Feature as `fine2coarse cluster` (gamma * [r, t, s] over the global cuboid slots); neighbours by
Euclidean distance, the query left out. Queries: the shapes whose source (or dataset file name)
matches a --query, default every shape. Writes {"k", "queries": [{"source", "subtype", "neighbours":
[{"source", "subtype", "distance"}, ...]}], "precision_at_k", "chance_precision"} (precision against the
sub-types the dataset records; null when none is known).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from fine2coarse.commands import _quoted, add_abstraction_options, output_file, positive_int, seed_int


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--checkpoint", required=True, metavar="CKPT", help="a trained checkpoint")
    p.add_argument("--data", required=True, metavar="DATASET", help="a prepared dataset (the collection searched)")
    p.add_argument("--out", required=True, metavar="JSON", help="where to write the neighbours")
    p.add_argument("--top-k", type=positive_int, default=5, help="neighbours per query (default: 5)")
    p.add_argument("--query", nargs="*", default=[], metavar="SOURCE", help="query shapes (default: all)")
    p.add_argument("--split", choices=("train", "test"), help="only this split (default: all shapes)")
    p.add_argument("--category", help="the category (default: the checkpoint's)")
    p.add_argument("--picture", metavar="PNG", help="also render query rows with their neighbours")
    p.add_argument("--picture-queries", type=positive_int, default=4, help="query rows in the picture (default: 4)")
    p.add_argument("--seed", type=seed_int, default=0, help="seed of the point subsets (default: 0)")
    add_abstraction_options(p)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def find_queries(shapes, wanted: list[str]) -> list[int]:
    """Positions of the shapes whose source, dataset name or file stem equals one of `wanted`."""
    out = []
    for w in wanted:
        hits = [i for i, s in enumerate(shapes) if w in (s.source, s.name, Path(s.name).name, Path(s.source).name)]
        if not hits:
            raise ValueError(f"--query {_quoted(w)}: no shape of the dataset has this source or name "
                             f"(e.g. {shapes[0].source!r}, {shapes[0].name!r})")
        out += hits
    return list(dict.fromkeys(out))


def run(args: argparse.Namespace) -> int:
    from fine2coarse.downstream.collection import predict_dataset
    from fine2coarse.downstream.retrieval import retrieve
    from fine2coarse.files import write_json

    inputs = [("--data", args.data), ("--checkpoint", args.checkpoint)]
    output_file(args.out, "--out", inputs)
    if args.picture:
        output_file(args.picture, "--picture", inputs)
    pred, cfg, meta = predict_dataset(args.checkpoint, args.data, split=args.split, category=args.category,
                                      seed=args.seed, device=args.device, progress=not args.no_progress,
                                      refine_steps=args.refine, keep_surplus=args.keep_surplus)
    for s in pred.skipped:  # one bad shape file never stops the collection
        print(f"retrieve: skipped {s['source']}: {s['reason']}")
    if not pred.shapes:
        raise ValueError(f"{args.data}: no shape could be read ({len(pred.skipped)} skipped, reasons above)")
    queries = find_queries(pred.shapes, args.query) if args.query else None
    res = retrieve([s.active for s in pred.shapes], k=args.top_k, queries=queries,
                   subtypes=[s.subtype for s in pred.shapes])
    out = {"category": args.category or meta.get("category"), "checkpoint": str(args.checkpoint), **res.to_dict(),
           "skipped": pred.skipped}
    write_json(Path(args.out), out)
    print(f"retrieve: top-{args.top_k} of {len(res.queries)} queries among {len(pred.shapes)} shapes")
    if res.precision is not None:
        print(f"    precision@{args.top_k} {res.precision:.3f} (a random ranking: {res.chance:.3f}) against sub-types")
    if args.picture:
        from fine2coarse.downstream.pictures import retrieval_rows

        n = min(args.picture_queries, len(res.queries))
        from fine2coarse.vis import save_png

        pl = retrieval_rows([s.merged for s in pred.shapes], res.queries[:n], res.neighbours[:n],
                            labels=[s.subtype for s in pred.shapes], off_screen=True)
        save_png(pl, args.picture)
        pl.close()
        print(f"wrote {args.picture}")
    print(f"wrote {args.out}")
    return 0
