"""The `fine2coarse` command line (also `python -m fine2coarse`).

Each sub-command lives in its own module `fine2coarse.commands.<name>` with two functions:
`add_arguments(parser)` and `run(args) -> int`. Modules are imported only when their command runs,
so `fine2coarse --help` stays fast and a command's heavy imports stay out of the others.

Errors: every expected failure prints one line, ``fine2coarse COMMAND: what is wrong, what was expected``,
and exits with 2 for bad usage or input (a missing or foreign file, a bad option or config value) and 1
for a run that failed (a diverged training run, a folder another process is writing). ``--debug``
(anywhere on the line) or ``F2C_DEBUG=1`` shows the Python traceback instead.
"""

from __future__ import annotations

import argparse
import importlib
import os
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
    parser.add_argument("--debug", action="store_true",
                        help="show the Python traceback of an error (anywhere on the line; or F2C_DEBUG=1)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, help in COMMANDS.items():
        p = sub.add_parser(name, help=help, description=help)
        if name == load:
            _module(name).add_arguments(p)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = os.environ.get("F2C_DEBUG", "") not in ("", "0")
    if "--debug" in argv:
        argv.remove("--debug")
        debug = True
    command = next((a for a in argv if not a.startswith("-")), None)
    load = command if command in COMMANDS else None
    try:
        parser = build_parser(load)
    except ModuleNotFoundError as e:
        print(f"fine2coarse {command}: not available in this installation ({e})", file=sys.stderr)
        return 2
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # argparse has printed its one-line usage error (or --help / --version)
        return e.code if isinstance(e.code, int) else (0 if e.code is None else 2)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        return int(_module(args.command).run(args) or 0)
    except KeyboardInterrupt:
        print(f"fine2coarse {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # noqa: BLE001 - one line for every failure (the traceback with --debug)
        if debug:
            raise
        code, text = describe_error(e)
        print(f"fine2coarse {args.command}: {text}", file=sys.stderr)
        return code


def describe_error(e: Exception) -> tuple[int, str]:
    """(exit code, one line) of an exception a command raised."""
    from fine2coarse.files import FolderInUse

    text = " ".join(str(e)[:4000].split()) or type(e).__name__
    if len(text) > 1000:  # one line, never a wall of text (a message that quotes a huge value)
        text = text[:997] + "..."
    if isinstance(e, FolderInUse):
        return 1, text
    if type(e).__name__ == "TrainingDiverged":
        return 1, text
    if isinstance(e, (ValueError, KeyError, LookupError)):
        return 2, text
    if isinstance(e, OSError):
        where = f"{e.filename}: " if getattr(e, "filename", None) else ""
        why = e.strerror or text
        if isinstance(e, FileNotFoundError):
            return 2, text if not e.strerror else f"{where}{why}"
        return 2, f"{where}{why} (expected a readable input and a writable output)"
    return 1, f"failed ({type(e).__name__}: {text}); rerun with --debug for the traceback"


if __name__ == "__main__":
    sys.exit(main())
