"""`fine2coarse config`: show a preset or saved configuration (with overrides) as YAML."""

from __future__ import annotations

import argparse

from fine2coarse.config import PRESETS, resolve


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("spec", nargs="?", default="paper", help=f"a preset {sorted(PRESETS)} or a .yaml/.json file")
    p.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="overrides")
    p.add_argument("--out", help="save the result to this .yaml or .json file")


def run(args: argparse.Namespace) -> int:
    import yaml

    cfg = resolve(args.spec).override(args.set)
    print(yaml.safe_dump(cfg.to_dict(), sort_keys=False), end="")
    if args.out:
        cfg.save(args.out)
    return 0
