"""`fine2coarse train`: train the fine-to-coarse network on a prepared dataset.

    fine2coarse train --config cpu --data DATASET --out RUN [--category chair] [--set key=value ...]
                      [--resume | --overwrite] [--init CKPT [--holdout F] [--check-every N]] [--device cpu|cuda|auto]
                      [--snapshots K]

A RUN that already holds a run (checkpoint.pt or log.jsonl) is refused unless --resume (continue it from
RUN/checkpoint.pt) or --overwrite (remove its checkpoint, log and snapshots and start again) is given.
--init CKPT fine-tunes a checkpoint (the same latents): its weights and pruning mask replace the random start, and
its architecture keys (width, kappa_max, ...: train.ARCHITECTURE_KEYS) replace the config's unless --set names them.
Keep-best: fine-tuning holds out --holdout (default 0.2) of each category's training shapes (seeded by the config's
seed; RUN/holdout.json lists them), scores the start and the network every --check-every steps (default 250) and at
the end by the IoU of its merged cuboids on them, and leaves the best of these, the start included, in
RUN/checkpoint.pt (the last step's weights in RUN/last.pt when an earlier check was kept); `--holdout 0` trains on
every shape and keeps the last step.

--snapshots K records the cuboids of the first test shape at K epochs into RUN/snapshots.json
(fine2coarse.snapshots; the course animates them from fine to coarse).

Several GPUs or nodes: `torchrun --nproc_per_node=G -m fine2coarse train ...` (DistributedDataParallel).
"""

from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    from fine2coarse.config import CATEGORIES, PRESETS

    p.add_argument("--config", default="cpu",
                   help=f"a preset {sorted(PRESETS)} or a saved .yaml/.json config (default: cpu)")
    p.add_argument("--data", required=True, help="prepared dataset folder (made by `fine2coarse prepare`)")
    p.add_argument("--out", required=True, help="run folder: config.yaml, log.jsonl, checkpoint.pt")
    p.add_argument("--category", default=None,
                   help=f"train on one category (e.g. {', '.join(CATEGORIES)}); default all")
    p.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="config overrides, e.g. epochs=50")
    p.add_argument("--resume", action="store_true", help="continue from RUN/checkpoint.pt")
    p.add_argument("--overwrite", action="store_true", help="replace the run RUN already holds (default: refuse)")
    p.add_argument("--init", default=None, metavar="CKPT",
                   help="start from this checkpoint's weights and latents (fine-tuning), e.g. "
                        "data_samples/checkpoints/chair.pt --set schedule=constant steps=1000")
    p.add_argument("--holdout", type=float, default=None, metavar="F",
                   help="with --init: hold out this share of each category's training shapes (at least 1) and keep "
                        "the best of the start and the checks on them (default: 0.2; 0: off, keep the last step)")
    p.add_argument("--check-every", type=int, default=None, metavar="N",
                   help="with --init: score the network on the held-out shapes every N steps (default: 250)")
    p.add_argument("--device", choices=("auto", "cpu", "cuda"), default=None, help="default: the config's device")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--snapshots", type=int, default=0, metavar="K",
                   help="record the first test shape's cuboids at K epochs into RUN/snapshots.json (default: none)")


def run(args: argparse.Namespace) -> int:
    import os
    import sys

    from fine2coarse.config import resolve
    from fine2coarse.files import FolderLock, ensure_output_dir
    from fine2coarse.train import check_run_folder

    cfg = resolve(args.config)
    if args.init is not None:  # the network's shape comes from the checkpoint it starts from
        from fine2coarse.train import with_architecture_of

        try:
            cfg = with_architecture_of(cfg, args.init, args.set)
        except (FileNotFoundError, ValueError) as e:
            print(f"fine2coarse train: --init {e}", file=sys.stderr)
            return 2
    cfg = cfg.override(args.set)
    _check_paths(args)
    if args.init is not None:
        from fine2coarse.checkpoints import check_init

        try:
            notes = check_init(args.init, cfg, args.category)
        except (FileNotFoundError, ValueError) as e:
            print(f"fine2coarse train: --init {e}", file=sys.stderr)
            return 2
        for line in notes:
            print(f"train: --init {line}")
    if args.holdout is not None and not 0 <= args.holdout < 1:
        print(f"fine2coarse train: --holdout {args.holdout}: expected a share in [0, 1) (0: off)", file=sys.stderr)
        return 2
    if args.check_every is not None and args.check_every <= 0:
        print(f"fine2coarse train: --check-every {args.check_every}: expected a number of steps > 0", file=sys.stderr)
        return 2
    if (args.holdout or args.check_every is not None) and args.init is None and not args.resume:
        print("fine2coarse train: --holdout and --check-every choose among fine-tuning checks: give --init CKPT "
              "(training from random weights keeps its last step)", file=sys.stderr)
        return 2
    if not 0 <= args.snapshots <= 10_000:
        print(f"fine2coarse train: --snapshots must be >= 0 and at most 10000, got {args.snapshots}", file=sys.stderr)
        return 2
    if int(os.environ.get("RANK", "0")) != 0:  # torchrun: rank 0 checks, locks and writes RUN
        return _train(args, cfg)
    ensure_output_dir(args.out)
    with FolderLock(args.out, "train"):
        check_run_folder(args.out, args.resume, args.overwrite)
        return _train(args, cfg)


def _check_paths(args) -> None:
    """RUN apart from the dataset and the --init checkpoint (--overwrite would remove it)."""
    from fine2coarse.files import check_apart

    check_apart(args.out, [("--data", args.data), ("--init", args.init)])


def _holdout(args) -> float | None:
    """keep-best's share: --holdout, else HOLDOUT_FRACTION for a new fine-tuning run of a prepared dataset (a resumed
    run keeps its own; the procedural corpus has no shapes to hold out)."""
    from fine2coarse.data.corpus import is_procedural
    from fine2coarse.train import HOLDOUT_FRACTION

    if args.holdout is not None or args.init is None or args.resume or is_procedural(args.data):
        return args.holdout
    return HOLDOUT_FRACTION


def _train(args, cfg) -> int:
    import sys

    from fine2coarse.train import TrainingDiverged, train

    snaps = None
    if args.snapshots > 0:
        from pathlib import Path

        from fine2coarse.snapshots import SnapshotRecorder

        snaps = SnapshotRecorder.first_test_shape(Path(args.out) / "snapshots.json", args.data, cfg,
                                                  args.category, args.snapshots, resume=args.resume)
    try:
        rec = train(cfg, args.out, data=args.data, category=args.category, resume=args.resume,
                    device=args.device, progress=not args.no_progress, on_epoch_end=snaps, announce=True,
                    init=args.init, holdout=_holdout(args), check_every=args.check_every)
    except TrainingDiverged as e:
        print(f"fine2coarse train: {e}", file=sys.stderr)
        return 1
    except (FileNotFoundError, ValueError) as e:
        if args.init is None or str(args.init) not in str(e):
            raise
        print(f"fine2coarse train: --init {e}", file=sys.stderr)
        return 2
    if rec:
        print(f"trained {rec['epoch'] + 1} epochs ({rec['steps_done']} steps): {rec['active_latents']} active latents, "
              f"{rec['mean_cuboids']:.2f} cuboids with gamma > 0.5 on average, loss {rec['loss']:.4f}; "
              f"wrote {args.out}")
    return 0
