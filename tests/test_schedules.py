"""The target functions Gamma(phi) against the paper's equations written out by hand, and the integer rule."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fine2coarse.schedules import KINDS, count_at_epoch, integer_count, target_count

K_MAX, K_MIN = 128, 7
PHI = np.linspace(0, 1, 1001)


@pytest.mark.parametrize("kind", ["linear", "cosine", "half-cos"])
def test_endpoints(kind):
    assert target_count(0.0, kind, K_MAX, K_MIN) == pytest.approx(K_MAX, abs=1e-12)
    assert target_count(1.0, kind, K_MAX, K_MIN) == pytest.approx(K_MIN, abs=1e-12)


def test_exp_follows_its_own_formula():
    assert target_count(0.0, "exp", K_MAX, K_MIN) == pytest.approx(K_MAX)
    assert target_count(1.0, "exp", K_MAX, K_MIN) == pytest.approx(K_MAX / 16)  # kappa_min is not in the formula
    np.testing.assert_allclose(target_count(PHI, "exp", K_MAX, K_MIN), K_MAX / (PHI + 1) ** 4, rtol=1e-14)
    assert target_count(1.0, "exp", K_MAX, 10) == target_count(1.0, "exp", K_MAX, 2)


@pytest.mark.parametrize("kind", ["linear", "exp", "cosine", "half-cos", "constant"])
def test_monotone_non_increasing(kind):
    g = target_count(PHI, kind, K_MAX, K_MIN)
    assert g.shape == PHI.shape
    assert np.all(np.diff(g) <= 1e-12)


# Hand-evaluated values of the paper's equation (kappa_max = 128, kappa_min = 7, so kappa_max - kappa_min = 121).
HAND = {
    # linear: 128 - 121 phi
    ("linear", 0.25): 128 - 121 * 0.25,          # 97.75
    ("linear", 0.5): 67.5,
    # exp: 128 (phi + 1)^-4
    ("exp", 0.5): 128 / 1.5 ** 4,                 # 25.2839...
    ("exp", 0.25): 128 / 1.25 ** 4,               # 52.4288
    # cosine: 7 + 121 (cos(pi phi) + 1) / 2
    ("cosine", 0.5): 7 + 121 * 0.5,               # 67.5
    ("cosine", 0.25): 7 + 121 * (math.sqrt(2) / 2 + 1) / 2,
    # half-cos: 7 + 121 (cos(pi/2 + pi/2 phi) + 1)
    ("half-cos", 0.5): 7 + 121 * (1 - math.sqrt(2) / 2),   # 42.4400...
    ("half-cos", 1 / 3): 7 + 121 * (1 - 0.5),               # cos(2 pi / 3) = -1/2 -> 67.5
    ("half-cos", 0.0): 128.0,
}


@pytest.mark.parametrize("kind,phi", list(HAND))
def test_values_by_hand(kind, phi):
    assert target_count(phi, kind, K_MAX, K_MIN) == pytest.approx(HAND[kind, phi], abs=1e-9)


def test_specific_numbers():
    assert target_count(0.5, "exp", K_MAX, K_MIN) == pytest.approx(25.28395, abs=1e-5)
    assert target_count(0.5, "half-cos", K_MAX, K_MIN) == pytest.approx(42.44008, abs=1e-5)


def test_half_cos_slope_at_start():
    h = 1e-6
    slope = (target_count(h, "half-cos", K_MAX, K_MIN) - K_MAX) / h
    assert slope == pytest.approx(-math.pi / 2 * (K_MAX - K_MIN), rel=1e-4)


def test_constant_kind_is_kappa_min():
    np.testing.assert_array_equal(target_count(PHI, "constant", K_MAX, K_MIN), np.full_like(PHI, K_MIN))


def test_array_and_scalar_agree():
    for kind in KINDS:
        arr = target_count(PHI[::50], kind, K_MAX, K_MIN)
        assert isinstance(target_count(0.3, kind, K_MAX, K_MIN), float)
        np.testing.assert_allclose(arr, [target_count(p, kind, K_MAX, K_MIN) for p in PHI[::50]])


def test_callable_kind():
    def quadratic(phi, kappa_max, kappa_min):
        return kappa_min + (kappa_max - kappa_min) * (1 - phi) ** 2

    assert target_count(0.5, quadratic, K_MAX, K_MIN) == pytest.approx(7 + 121 / 4)
    assert count_at_epoch(5, 10, quadratic, K_MAX, K_MIN) == round(7 + 121 / 4)


# -------------------------------------------------------------------------------------------------
def test_integer_rule_rounds_half_up_and_clamps():
    assert integer_count(42.49, 7) == 42
    assert integer_count(42.5, 7) == 43        # halves round up (not to even)
    assert integer_count(41.5, 7) == 42
    assert integer_count(3.2, 7) == 7          # never below kappa_min
    assert integer_count(200.0, 7, 128) == 128  # never above kappa_max when given
    assert integer_count(200.0, 7) == 200
    out = integer_count(np.array([0.0, 6.6, 7.4, 7.5, 127.6]), 7, 128)
    assert out.dtype == np.int64
    np.testing.assert_array_equal(out, [7, 7, 7, 8, 128])


@pytest.mark.parametrize("kind", ["linear", "exp", "cosine", "half-cos"])
def test_count_at_epoch(kind):
    epochs = 1000
    counts = np.array([count_at_epoch(e, epochs, kind, K_MAX, K_MIN) for e in range(epochs + 1)])
    assert counts[0] == K_MAX
    assert counts.min() >= K_MIN and counts.max() <= K_MAX
    assert np.all(np.diff(counts) <= 0)
    expected_end = 8 if kind == "exp" else K_MIN  # exp ends at 128 / 16 = 8
    assert counts[-1] == expected_end
    mid = count_at_epoch(500, epochs, kind, K_MAX, K_MIN)
    assert mid == math.floor(target_count(0.5, kind, K_MAX, K_MIN) + 0.5)


def test_exp_count_never_below_kappa_min():
    assert count_at_epoch(100, 100, "exp", 128, 10) == 10  # Gamma = 8 < kappa_min = 10


# -------------------------------------------------------------------------------------------------
def test_unknown_kind_names_the_allowed_values():
    with pytest.raises(ValueError) as e:
        target_count(0.5, "sigmoid")
    msg = str(e.value)
    assert "sigmoid" in msg and all(k in msg for k in ("linear", "exp", "cosine", "half-cos"))


@pytest.mark.parametrize("phi", [-0.01, 1.01, float("nan"), np.array([0.2, 1.5])])
def test_phi_outside_unit_interval(phi):
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        target_count(phi, "linear", K_MAX, K_MIN)


def test_kappa_min_above_kappa_max():
    with pytest.raises(ValueError, match="kappa_min"):
        target_count(0.5, "half-cos", 7, 128)


@pytest.mark.parametrize("epoch,epochs", [(-1, 10), (11, 10), (0, 0)])
def test_bad_epochs(epoch, epochs):
    with pytest.raises(ValueError, match="epoch"):
        count_at_epoch(epoch, epochs, "linear", K_MAX, K_MIN)
