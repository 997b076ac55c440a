# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.8
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 01 · Target functions Γ(φ): solutions
#
# **Runtime** (measured on 2 CPU cores shared with other work, one torch thread: `docs/results/course_times.json`):
# learner mode 6 to 7 s, fast mode (`F2C_FAST=1`) 4 to 8 s.

# %% tags=["parameters"]
import os

FAST = os.environ.get("F2C_FAST", "0") == "1"

# %%
import numpy as np

from fine2coarse import vis
from fine2coarse.course import check_exercise
from fine2coarse.schedules import count_at_epoch, integer_count, target_count

K_MAX, K_MIN, EPOCHS = 128, 7, 1000
PAPER_KINDS = ("linear", "exp", "cosine", "half-cos")

# %% [markdown]
# ## 1. When does each kind reach 2·κ_min?

# %%
first_epoch = {}
for kind in PAPER_KINDS:
    counts = np.array([count_at_epoch(e, EPOCHS, kind, K_MAX, K_MIN) for e in range(EPOCHS + 1)])
    first_epoch[kind] = int(np.argmax(counts <= 2 * K_MIN))  # every kind ends at <= 2 κ_min, so argmax is the first
    print(f"{kind:9s} first epoch with <= {2 * K_MIN} cuboids: {first_epoch[kind]:4d} "
          f"({100 * first_epoch[kind] / EPOCHS:.0f} % of training; {EPOCHS - first_epoch[kind]} epochs with few cuboids)")

# half-cos by hand: the count is <= 2κ_min once Γ < 2κ_min + 1/2 (rounding to nearest), i.e.
# κ_min + (κ_max − κ_min)(1 − sin(πφ/2)) < 2κ_min + 1/2  ⇔  φ > (2/π) arcsin(1 − (κ_min + 1/2)/(κ_max − κ_min))
phi_half_cos = 2 / np.pi * np.arcsin(1 - (K_MIN + 0.5) / (K_MAX - K_MIN))
print(f"half-cos by hand: φ = {phi_half_cos:.3f}")
assert abs(first_epoch["half-cos"] - phi_half_cos * EPOCHS) <= 1
assert first_epoch["exp"] < first_epoch["half-cos"] < first_epoch["cosine"] < first_epoch["linear"]

# %% [markdown]
# Expected output: exp first (epoch 724, 72 %), then half-cos (epoch 775, about 78 %), cosine (84 %) and linear
# (94 %). So with half-cos the network trains the last ~22 % of the run (225 of 1000 epochs) with at most
# 2·κ_min cuboids, against only ~6 % with linear: linear's target keeps moving until the last epochs, which is the
# paper's explanation of its weaker result ("the network has very limited time to adjust its weights in the final
# epochs"). exp gets there earliest but, as the paper says, "is forced to discard a large number of primitives
# already in the first stage of training".

# %% [markdown]
# ## 2. Mean number of cuboids over training

# %%
for kind in PAPER_KINDS:
    mean = np.mean([count_at_epoch(e, EPOCHS, kind, K_MAX, K_MIN) for e in range(EPOCHS + 1)])
    print(f"{kind:9s} mean count {mean:6.1f} = {100 * mean / K_MAX:5.1f}% of κ_max")

# %% [markdown]
# Analytically the mean of half-cos is κ_min + (κ_max − κ_min)(1 − 2/π) ≈ 0.36·(κ_max − κ_min) + κ_min:

# %%
print(K_MIN + (K_MAX - K_MIN) * (1 - 2 / np.pi))

# %% [markdown]
# ## 3. An exp that ends at κ_min

# %%
def exp_to_min(phi, kappa_max, kappa_min):
    return kappa_min + (kappa_max - kappa_min) * ((phi + 1.0) ** -4 - 1 / 16) / (15 / 16)


assert np.isclose(target_count(0.0, exp_to_min, K_MAX, K_MIN), K_MAX)
assert np.isclose(target_count(1.0, exp_to_min, K_MAX, K_MIN), K_MIN)
vis.plot_schedules(K_MAX, K_MIN, EPOCHS, kinds=["exp", exp_to_min])


# %% [markdown]
# ## Implement it: ★ half-cos and ★★ the integer count
#
# The lesson's checker cells, run on the answers (they must agree with the package on every case).

# %%
def my_half_cos(phi, kappa_max, kappa_min):
    return kappa_min + (kappa_max - kappa_min) * (np.cos(np.pi / 2 + np.pi / 2 * np.asarray(phi)) + 1)


def my_count(gamma, kappa_min, kappa_max):
    # floor(Γ + 0.5) rounds halves up; np.round would send 42.5 to 42 (halves to even)
    return np.clip(np.floor(np.asarray(gamma) + 0.5), kappa_min, kappa_max).astype(np.int64)


rng = np.random.default_rng(1)
cases = [(rng.uniform(0, 1, 64), float(rng.integers(16, 257)), float(rng.integers(1, 16))) for _ in range(5)]
assert check_exercise(my_half_cos, lambda phi, a, b: target_count(phi, "half-cos", a, b), cases, name="my_half_cos")
cases = [(np.concatenate([rng.uniform(0, 140, 60), [0.5, 7.5, 42.5, 127.5]]), 7, 128),
         (rng.integers(0, 60, 64) + 0.5, 10, 50), (rng.uniform(-5, 300, 64), 1, 256)]
assert check_exercise(my_count, integer_count, cases, name="my_count")
# np.round is the classic mistake: the checker catches it on the exact halves
assert not check_exercise(lambda g, lo, hi: np.clip(np.round(g), lo, hi), integer_count, cases, name="np.round")
