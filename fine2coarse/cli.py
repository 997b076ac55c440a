"""The `fine2coarse` command line (also `python -m fine2coarse`).

Each sub-command lives in its own module `fine2coarse.commands.<name>` with two functions:
`add_arguments(parser)` and `run(args) -> int`. Modules are imported only when their command runs,
so `fine2coarse --help` stays fast and a command's heavy imports stay out of the others.
"""

from __future__ import annotations

import argparse
import importlib
import sys

# name -> one-line help. The module is fine2coarse.commands.<name with '-' as '_'>.
COMMANDS = {
    "schedule": "print or plot the target function Gamma(phi) and its integer cuboid counts",
    "config": "print a preset or a saved configuration, with overrides applied",
    "generate": "write procedural part-labelled shapes (chair, table, airplane, human)",
    "prepare": "turn meshes (file, folder, ShapeNet tree) into a training dataset",
    "train": "train the fine-to-coarse network",
    "abstract": "predict, merge and export the cuboid abstraction of shapes",
    "evaluate": "the paper's table: Num, CD, IoU with baselines and the merge sweep",
    "cosegment": "co-segmentation by cuboid index voting (mAcc, mIoU)",
    "cluster": "k-means clustering of shapes on their cuboid parameters",
    "retrieve": "nearest-neighbour retrieval of shapes on their cuboid parameters",
    "symmetry": "partial symmetry groups of the cuboids by ICP with reflections",
    "demo": "the main job on the bundled samples: abstract, evaluate and report to outputs/",
}


def _module(name: str):
    return importlib.import_module(f"fine2coarse.commands.{name.replace('-', '_')}")


def build_parser(load: str | None = None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="fine2coarse",
        description="Learning fine-to-coarse cuboid shape abstraction (Kobsik et al.)",
    )
    from fine2coarse import __version__

    parser.add_argument("--version", action="version", version=f"fine2coarse {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, help in COMMANDS.items():
        p = sub.add_parser(name, help=help, description=help)
        if name == load:
            _module(name).add_arguments(p)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    command = next((a for a in argv if not a.startswith("-")), None)
    load = command if command in COMMANDS else None
    try:
        parser = build_parser(load)
    except ModuleNotFoundError as e:
        print(f"fine2coarse {command}: not available in this installation ({e})", file=sys.stderr)
        return 2
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        return int(_module(args.command).run(args) or 0)
    except (ValueError, FileNotFoundError) as e:
        print(f"fine2coarse {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"fine2coarse {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
