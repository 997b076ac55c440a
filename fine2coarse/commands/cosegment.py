"""`fine2coarse cosegment`: co-segmentation by cuboid index voting (mAcc, mIoU per category).

    fine2coarse cosegment --checkpoint CKPT [CKPT ...] --data DATASET --out coseg.json
                          [--key ancestors|index] [--merge-threshold T] [--seed S]

For every checkpoint (one per category, as trained): predict the train and test shapes of its category,
let the annotated train shapes vote a part label for every cuboid key, transfer the labels to the test
points by nearest cuboid and score them (fine2coarse/downstream/cosegmentation.py defines the averaging).
Writes {category: {"mAcc": .., "mIoU": .., "per_part": {part: {"acc": .., "iou": ..}}, ...}} with
fractions in [0, 1], plus the shape counts, the key and the label of every key.

By default the cuboids are the merged abstraction and the key is the ancestor code (the paper's
"after merging"); `--merge-threshold 0` uses the unmerged cuboids with gamma > 0.5 and `--key index`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from fine2coarse.commands import add_abstraction_options, finite_float, output_file, seed_int


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--checkpoint", required=True, nargs="+", metavar="CKPT",
                   help="trained checkpoint(s), one per category")
    p.add_argument("--data", required=True, metavar="DATASET", help="a prepared dataset with part labels")
    p.add_argument("--out", required=True, metavar="JSON", help="where to write the scores")
    p.add_argument("--key", choices=("ancestors", "index"),
                   help="cuboid key that votes: ancestor code (default with merging) or global index (default without)")
    p.add_argument("--merge-threshold", type=finite_float, metavar="T",
                   help="theta_merge (default: the category's; 0 or less: no merging)")
    p.add_argument("--category", help="the category of the checkpoint's shapes (default: the checkpoint's)")
    p.add_argument("--seed", type=seed_int, default=0, help="seed of the point subsets the network sees (default: 0)")
    add_abstraction_options(p)
    p.add_argument("--no-progress", action="store_true", help="no progress bars")


def run(args: argparse.Namespace) -> int:
    from fine2coarse.downstream.collection import (
        labelled_shapes,
        load_checkpoint,
        predict_dataset,
        refined_part_changes,
    )
    from fine2coarse.downstream.cosegmentation import cosegment
    from fine2coarse.files import write_json

    output_file(args.out, "--out", [("--data", args.data), *(("--checkpoint", c) for c in args.checkpoint)])
    merging = args.merge_threshold is None or args.merge_threshold > 0
    key = args.key or ("ancestors" if merging else "index")
    results = {}
    for ckpt in args.checkpoint:
        model, cfg, meta = load_checkpoint(ckpt, args.device)
        category = args.category or meta.get("category")
        if not category:
            raise ValueError(f"{ckpt}: the checkpoint names no category; pass --category")
        common = dict(category=category, merge_threshold=args.merge_threshold, seed=args.seed,
                      progress=not args.no_progress, refine_steps=args.refine, keep_surplus=args.keep_surplus)
        train_pred, _, _ = predict_dataset((model, cfg, meta), args.data, split="train", **common)
        test_pred, _, _ = predict_dataset((model, cfg, meta), args.data, split="test", **common)
        train, skipped_train = labelled_shapes(train_pred)
        test, skipped_test = labelled_shapes(test_pred)
        scores, _ = cosegment(train, test, key=key)
        scores["skipped"] = train_pred.skipped + test_pred.skipped + skipped_train + skipped_test + scores["skipped"]
        scores["merge_threshold"] = (cfg.merge_threshold_for(category) if args.merge_threshold is None
                                     else args.merge_threshold)
        scores["checkpoint"] = str(ckpt)
        scores["empty_predictions"] = train_pred.empty + test_pred.empty
        scores["refine_steps"] = args.refine
        if args.refine:
            scores["part_changes"] = refined_part_changes(test_pred)
            ch = scores["part_changes"]
            print(f"cosegment {category}: {ch['changed']} of {ch['cuboids']} refined test cuboids ended on another "
                  "part than they started (majority label of their nearest points)")
        results[category] = scores
        print(f"cosegment {category}: mAcc {scores['mAcc']:.3f}  mIoU {scores['mIoU']:.3f}  "
              f"({scores['train_shapes']} train / {scores['shapes']} test shapes, key {key})")
        for part, v in scores["per_part"].items():
            print(f"    {part:<10} acc {v['acc']:.3f}  iou {v['iou']:.3f}")
        for s in scores["skipped"]:
            print(f"    skipped {s['source']}: {s['reason']}")
    write_json(Path(args.out), results)
    print(f"wrote {args.out}")
    return 0
