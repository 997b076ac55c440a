"""One module per `fine2coarse` sub-command: `add_arguments(parser)` and `run(args) -> int`.

Argument types shared by the commands: `finite_float` (refuses nan and inf), `positive_int`; the options every
command that abstracts a collection first takes alike: `add_abstraction_options` (--device, --refine,
--keep-surplus).
"""

from __future__ import annotations

import argparse
import math


def finite_float(text: str) -> float:
    """argparse type: a finite number (nan and inf are refused with a one-line message)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}")
    return value


def add_abstraction_options(p: argparse.ArgumentParser) -> None:
    """--device, --refine [STEPS] and --keep-surplus, as the downstream commands (cosegment, cluster, retrieve,
    symmetry) take them before their own work: fine2coarse.abstraction's options."""
    p.add_argument("--device", default="cpu", choices=("auto", "cpu", "cuda"), help="where the network runs")
    p.add_argument("--refine", type=int, nargs="?", const=200, default=0, metavar="STEPS",
                   help="refine the kept cuboids on each shape first (fine2coarse.refine; --refine alone: 200 steps)")
    p.add_argument("--keep-surplus", action="store_true",
                   help="keep cuboids that cover < 1%% of the surface points (default: discard them)")
