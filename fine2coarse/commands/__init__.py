"""One module per `fine2coarse` sub-command: `add_arguments(parser)` and `run(args) -> int`.

Argument types shared by the commands: `finite_float` (refuses nan and inf), `positive_int`, `bounded_int(lo, hi)`
(every count has a range that keeps memory and time bounded), `seed_int`, `refine_steps`; the options every command
that abstracts a collection first takes alike: `add_abstraction_options` (--device, --refine, --keep-surplus);
`output_file`: an output file checked before the work (regular or new, writable, apart from the inputs).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

# DECISION: 50 times the default of 200 refinement steps; about 10 s per shape on one CPU core at the default.
MAX_REFINE_STEPS = 10_000
MAX_SEED = 2**32 - 1  # numpy's seed words


def _quoted(text: str, limit: int = 40) -> str:
    """repr of a command-line value, cut to `limit` characters (a message never repeats a huge value)."""
    return repr(text if len(text) <= limit else text[:limit] + "...")


def finite_float(text: str) -> float:
    """argparse type: a finite number (nan and inf are refused with a one-line message)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {_quoted(text)}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {_quoted(text)}")
    return value


def bounded_int(lo: int, hi: int | None = None):
    """argparse type: an integer in [lo, hi] (hi None: no upper bound)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {_quoted(text)}") from None
        if value < lo or (hi is not None and value > hi):
            want = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
            raise argparse.ArgumentTypeError(f"expected a whole number {want}, got {_quoted(text)}")
        return value

    parse.__name__ = "int"
    return parse


positive_int = bounded_int(1, 1_000_000)  # counts of shapes, clusters, neighbours, epochs
positive_int.__doc__ = "argparse type: an integer in [1, 1000000]."
seed_int = bounded_int(0, MAX_SEED)
refine_steps = bounded_int(0, MAX_REFINE_STEPS)


def output_file(path, option: str = "--out", inputs=()) -> Path:
    """The output file `path` of a command, checked before its work: not a folder, new or a regular file (never a
    symlink, device or FIFO), in a writable folder, and neither an input nor inside an input folder. inputs: (label,
    path) pairs. Raises ValueError in one line."""
    from fine2coarse.files import check_apart, check_output_file, ensure_output_dir

    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{option} {path}: is a folder, expected the path of a file to write")
    check_output_file(path, option)
    check_apart(path, inputs, option, folder=False)
    ensure_output_dir(path.parent, option)
    return path


def add_abstraction_options(p: argparse.ArgumentParser) -> None:
    """--device, --refine [STEPS] and --keep-surplus, as the downstream commands (cosegment, cluster, retrieve,
    symmetry) take them before their own work: fine2coarse.abstraction's options."""
    from fine2coarse.refine import DEFAULT_STEPS

    p.add_argument("--device", default="cpu", choices=("auto", "cpu", "cuda"), help="where the network runs")
    p.add_argument("--refine", type=refine_steps, nargs="?", const=DEFAULT_STEPS, default=0, metavar="STEPS",
                   help=f"refine the kept cuboids on each shape first (fine2coarse.refine; --refine alone: "
                        f"{DEFAULT_STEPS} steps; "
                        f"at most {MAX_REFINE_STEPS})")
    p.add_argument("--keep-surplus", action="store_true",
                   help="keep cuboids that cover < 1%% of the surface points (default: discard them)")
