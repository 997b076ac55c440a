"""The cuboid target function Gamma(phi): how many cuboids training aims for at progress phi.

The paper (section "Ablation Study and Analysis", equation of the target functions), with
phi = epoch_cur / epoch_max in [0, 1]:

    linear    Gamma = kappa_max - (kappa_max - kappa_min) * phi
    exp       Gamma = kappa_max * (phi + 1)^-4
    cosine    Gamma = kappa_min + (kappa_max - kappa_min) * (cos(pi * phi) + 1) / 2
    half-cos  Gamma = kappa_min + (kappa_max - kappa_min) * (cos(pi/2 + pi/2 * phi) + 1)   (the paper's default)

linear, cosine and half-cos run from kappa_max at phi = 0 to kappa_min at phi = 1. exp ignores kappa_min
in its formula (it ends at kappa_max / 16); the integer count below never goes under kappa_min.
constant  Gamma = kappa_min   (no fine-to-coarse schedule: the `fixed_count` baseline)

half-cos drops fastest at the start (slope -pi/2 * (kappa_max - kappa_min)) and flattens at the end,
which leaves the network time to settle on the final count.

    >>> target_count(0.5, "half-cos", 128, 7)         # doctest: +ELLIPSIS
    42.4...
    >>> integer_count(42.44, kappa_min=7, kappa_max=128)
    42

Training reads Gamma once per epoch through `target_at` (the schedule span, the real Gamma for the log and
its integer count for L_abs):

    >>> target_at(0.25, "half-cos", 128, 7, span=0.5)  # Gamma at min(0.25 / 0.5, 1)   # doctest: +ELLIPSIS
    Target(gamma=42.44..., count=42)
"""

from __future__ import annotations

import math
from typing import Callable, NamedTuple, Union

import numpy as np

KINDS = ("linear", "exp", "cosine", "half-cos", "constant")

# A user-defined target function: f(phi, kappa_max, kappa_min) -> Gamma.
TargetFunction = Callable[[np.ndarray, float, float], np.ndarray]
Kind = Union[str, TargetFunction]


def _finite_number(x, name: str) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)) or not np.isfinite(x):
        raise ValueError(f"{name} must be a finite number, got {x!r}")
    return float(x)


def _check(phi: np.ndarray, kappa_max: float, kappa_min: float) -> None:
    _finite_number(kappa_max, "kappa_max")
    _finite_number(kappa_min, "kappa_min")
    if kappa_min > kappa_max:
        raise ValueError(f"kappa_min ({kappa_min}) must not exceed kappa_max ({kappa_max})")
    if kappa_min < 0:
        raise ValueError(f"kappa_min must be >= 0, got {kappa_min}")
    if not np.all(np.isfinite(phi)) or np.any(phi < 0.0) or np.any(phi > 1.0):
        raise ValueError(f"phi must lie in [0, 1] (phi = epoch / epochs), got {phi}")


def target_count(phi, kind: Kind = "half-cos", kappa_max: float = 128, kappa_min: float = 7):
    """Gamma(phi) as a real number (a float for scalar phi, an array otherwise).

    phi: progress epoch / epochs in [0, 1], a scalar or an array.
    kind: one of KINDS, or a callable f(phi, kappa_max, kappa_min).
    """
    scalar = np.ndim(phi) == 0
    p = np.asarray(phi, dtype=np.float64)
    _check(p, kappa_max, kappa_min)
    k_max, k_min = float(kappa_max), float(kappa_min)
    if callable(kind):
        out = np.asarray(kind(p, k_max, k_min), dtype=np.float64)
    elif kind == "linear":
        out = k_max - (k_max - k_min) * p
    elif kind == "exp":
        out = k_max * (p + 1.0) ** -4
    elif kind == "cosine":
        out = k_min + (k_max - k_min) * 0.5 * (np.cos(math.pi * p) + 1.0)
    elif kind == "half-cos":
        out = k_min + (k_max - k_min) * (np.cos(0.5 * math.pi + 0.5 * math.pi * p) + 1.0)
    elif kind == "constant":
        out = np.full_like(p, k_min)
    else:
        raise ValueError(f"unknown target function kind {kind!r}; allowed kinds are {list(KINDS)} or a callable")
    return float(out) if scalar else out


def integer_count(target, kappa_min: int, kappa_max: int | None = None):
    """The integer number of cuboids the abstraction loss asks for, from the target Gamma (a number or an array).

    Rule: round to the nearest integer (halves round up: floor(Gamma + 0.5)), never below kappa_min
    and, when given, never above kappa_max.
    """
    g = np.asarray(target, dtype=np.float64)
    if not np.isfinite(g).all():
        raise ValueError(f"integer_count: Gamma must be finite, got {target!r}")
    _finite_number(kappa_min, "kappa_min")
    if kappa_max is not None:
        _finite_number(kappa_max, "kappa_max")
    g = np.floor(g + 0.5)
    g = np.maximum(g, kappa_min)
    if kappa_max is not None:
        g = np.minimum(g, kappa_max)
    g = g.astype(np.int64)
    return int(g) if g.ndim == 0 else g


def count_at_epoch(epoch: int, epochs: int, kind: Kind, kappa_max: int, kappa_min: int, span: float = 1.0) -> int:
    """Integer Gamma(phi) for `epoch` in [0, epochs], phi = epoch / epochs (span: see schedule_progress)."""
    if epochs <= 0 or not 0 <= epoch <= epochs:
        raise ValueError(f"epoch must lie in [0, epochs={epochs}], got {epoch}")
    return target_at(epoch / epochs, kind, kappa_max, kappa_min, span).count


class Target(NamedTuple):
    """What the abstraction loss aims for at one moment of training: Gamma (real) and its integer count."""

    gamma: float
    count: int


def target_at(phi: float, kind: Kind, kappa_max: int, kappa_min: int, span: float = 1.0) -> Target:
    """Gamma read at progress phi = epoch / epochs with the schedule span, and its integer count:

        gamma = Gamma(min(phi / span, 1))   (target_count, schedule_progress; span 1 = the paper)
        count = integer_count(gamma, kappa_min, kappa_max)
    """
    gamma = target_count(schedule_progress(phi, span), kind, kappa_max, kappa_min)
    return Target(gamma, integer_count(gamma, kappa_min, kappa_max))


def schedule_progress(phi: float, span: float = 1.0) -> float:
    """The phi at which Gamma is read when it falls over the first `span` of training: min(phi / span, 1).

    span = 1 is the paper (phi = epoch / epochs). With span < 1, Gamma reaches kappa_min at phi = span and
    stays there.
    """
    if not 0.0 < span <= 1.0:
        raise ValueError(f"schedule span must lie in (0, 1], got {span}")
    if not np.isfinite(phi) or phi < 0:
        raise ValueError(f"phi must be a finite number >= 0 (phi = epoch / epochs), got {phi}")
    return min(float(phi) / span, 1.0)
