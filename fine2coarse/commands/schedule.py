"""`fine2coarse schedule`: the target function Gamma(phi) as a table or a plot."""

from __future__ import annotations

import argparse

from fine2coarse.commands import bounded_int, positive_int
from fine2coarse.schedules import KINDS, count_at_epoch, target_count


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--kind", default="half-cos", choices=KINDS, help="target function (default: half-cos)")
    p.add_argument("--kappa-max", type=bounded_int(1, 100_000), default=128, help="kappa_max (default: 128)")
    p.add_argument("--kappa-min", type=bounded_int(0, 100_000), default=7, help="kappa_min (default: 7)")
    p.add_argument("--epochs", type=positive_int, default=1000, help="epochs (default: 1000)")
    p.add_argument("--every", type=bounded_int(0, 1_000_000), default=0,
                   help="print every k-th epoch (default: about 20 rows)")
    p.add_argument("--plot", metavar="PNG", help="also plot all four target functions to this file")


def run(args: argparse.Namespace) -> int:
    if args.every < 0:
        raise ValueError(f"--every {args.every}: expected 0 (about 20 rows) or a positive step")
    if not 0 <= args.kappa_min <= args.kappa_max:
        raise ValueError(f"--kappa-min {args.kappa_min}: expected kappa_min in [0, --kappa-max {args.kappa_max}]")
    every = args.every or max(1, args.epochs // 20)
    print(f"{'epoch':>6} {'phi':>6} {'Gamma':>8} {'count':>6}")
    for e in list(range(0, args.epochs, every)) + [args.epochs]:
        g = target_count(e / args.epochs, args.kind, args.kappa_max, args.kappa_min)
        print(f"{e:>6} {e / args.epochs:>6.3f} {g:>8.2f} "
              f"{count_at_epoch(e, args.epochs, args.kind, args.kappa_max, args.kappa_min):>6}")
    if args.plot:
        from fine2coarse.vis import plot_schedules

        fig = plot_schedules(args.kappa_max, args.kappa_min, args.epochs)
        fig.savefig(args.plot, dpi=120, bbox_inches="tight")
        print(f"wrote {args.plot}")
    return 0
