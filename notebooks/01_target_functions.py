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
# # 01 · Target functions Γ(φ): from many cuboids to few
#
# **What you will understand.** How fine2coarse decides *how many* cuboids the network may use at each moment of
# training: the target function Γ(φ), the four shapes the paper compares (linear, exp, cosine, half-cos), and the
# rule that turns the real number Γ into the integer count the abstraction loss asks for.
#
# **What it builds on.** Nothing but Python and numpy. This is the first notebook of the course.
#
# **Paper.** Section *Cuboid Shape Abstraction → Loss Formulation → Abstraction loss* (the linear Γ and
# L_abs) and *Ablation Study and Analysis* (the equation of the four target functions, Table "Ablation").
#
# Training starts with κ_max cuboid latents (128 in the paper): so many cuboids that the network can
# *reconstruct* the shape closely. Γ(φ) then lowers the number of cuboids that are allowed to exist as the training
# progress φ = epoch / epoch_max goes from 0 to 1, until κ_min (7; 10 for chairs) remain: a coarse *abstraction*.
#
# **Runtime** (measured on 2 CPU cores shared with other work, one torch thread: `docs/results/course_times.json`):
# learner mode 7 to 17 s, fast mode (`F2C_FAST=1`) 6 to 15 s.

# %% tags=["parameters"]
import os

FAST = os.environ.get("F2C_FAST", "0") == "1"  # tests set F2C_FAST=1; nothing here is heavy anyway
EPOCHS = 200 if FAST else 1000                 # epoch_max of the plots (the paper trains 1000 epochs)

# %%
import numpy as np

from fine2coarse import vis
from fine2coarse.schedules import count_at_epoch, integer_count, target_count

# %% [markdown]
# ## The four target functions
#
# With φ = epoch_cur / epoch_max ∈ [0, 1] the paper's equation reads
#
# $$
# \Gamma(\phi) =
# \begin{cases}
#   \kappa_{max} - (\kappa_{max} - \kappa_{min})\,\phi & \text{linear}\\
#   \kappa_{max}\,(\phi + 1)^{-4} & \text{exp}\\
#   \kappa_{min} + (\kappa_{max} - \kappa_{min})\,\tfrac12\,(\cos(\pi\phi) + 1) & \text{cosine}\\
#   \kappa_{min} + (\kappa_{max} - \kappa_{min})\,(\cos(\tfrac{\pi}{2} + \tfrac{\pi}{2}\phi) + 1) & \text{half-cos}
# \end{cases}
# $$
#
# `fine2coarse.schedules.target_count(phi, kind, kappa_max, kappa_min)` implements it. Let us check a few values by
# hand before we plot anything.

# %%
k_max, k_min = 128, 7
for kind in ("linear", "exp", "cosine", "half-cos"):
    values = [target_count(phi, kind, k_max, k_min) for phi in (0.0, 0.5, 1.0)]
    print(f"{kind:9s} Γ(0) = {values[0]:7.2f}   Γ(0.5) = {values[1]:7.2f}   Γ(1) = {values[2]:7.2f}")

# half-cos at φ = 0.5 by hand: κ_min + (κ_max − κ_min)(cos(3π/4) + 1)
by_hand = k_min + (k_max - k_min) * (np.cos(0.75 * np.pi) + 1)
assert np.isclose(target_count(0.5, "half-cos", k_max, k_min), by_hand)

# %% [markdown]
# linear, cosine and half-cos all run from κ_max to κ_min. **exp** has no κ_min in its formula: it ends at
# κ_max / 16 = 8 for κ_max = 128, and falls fastest of all at the start.
#
# Here are all four over a training run. The thick lines are Γ; the thin steps are the integer counts.

# %%
vis.plot_schedules(kappa_max=k_max, kappa_min=k_min, epochs=EPOCHS)

# %% [markdown]
# ## From Γ to an integer number of cuboids
#
# The abstraction loss L_abs is a binary cross-entropy whose targets are t_i = 1 for the Γ(φ) cuboids with the largest
# existence probability γ_i and t_i = 0 for the rest, so it needs an integer. fine2coarse **rounds to the nearest
# integer (halves up) and never goes below κ_min** (nor above κ_max): `integer_count(Γ, κ_min, κ_max)`.
# That floor matters for `exp`, whose Γ ends at 8 but would pass below κ_min if κ_min were larger.

# %%
print(integer_count(42.49, kappa_min=7), integer_count(42.5, kappa_min=7), integer_count(3.2, kappa_min=7))
print("exp at the end with κ_min = 10:", target_count(1.0, "exp", 128, 10), "→", count_at_epoch(EPOCHS, EPOCHS, "exp", 128, 10))

# %% [markdown]
# `count_at_epoch(epoch, epochs, kind, κ_max, κ_min)` combines both steps. The table below shows how quickly each
# kind gives up its cuboids: half-cos drops with slope −π/2·(κ_max − κ_min) at the start and flattens at the end,
# which leaves the network time to settle on its final few cuboids. The paper found half-cos best (its default).

# %%
epochs_shown = np.linspace(0, EPOCHS, 6).astype(int)
print("epoch   " + "  ".join(f"{e:>5d}" for e in epochs_shown))
for kind in ("linear", "exp", "cosine", "half-cos"):
    print(f"{kind:8s}" + "  ".join(f"{count_at_epoch(e, EPOCHS, kind, k_max, k_min):>5d}" for e in epochs_shown))

# %% [markdown]
# ## Explore Γ(φ) with sliders
#
# Move κ_max, κ_min, the number of epochs and the kind. The chosen kind is drawn bold, the epoch slider marks one
# epoch and prints its count, and the table lists the integer counts at eleven epochs.
# (κ_min can never exceed κ_max: its slider follows κ_max.)
#
# The **schedule span** is fine2coarse's addition (`Config.schedule_span`, `schedules.schedule_progress`): Γ is read
# at φ' = min(φ / span, 1), so it reaches κ_min after the first `span` of training and holds it. span = 1 is the
# paper; the cpu preset of notebook 06 uses 0.5, so that a short run keeps half its epochs for the final cuboids to
# settle. Set it to 0.5 and watch the dash-dotted line.

# %%
explorer = vis.schedule_explorer(kappa_max=k_max, kappa_min=k_min, kind="half-cos", epochs=EPOCHS)
explorer

# %% [markdown]
# A slider move is just a change of the widget's value, so code can do the same. The check below moves the sliders
# of a *second* explorer that is never shown, so the one above keeps whatever you set (the tests use this cell: the
# picture must change when a slider moves).

# %%
probe = vis.schedule_explorer(kappa_max=k_max, kappa_min=k_min, kind="half-cos", epochs=EPOCHS)
before = probe.pngs[0]
probe.set(kind="linear", kappa_min=20)
assert probe.pngs[0] != before
probe.set(kind="half-cos", kappa_min=k_min, span=0.5, epoch=EPOCHS // 2)
assert f"<b>{k_min}</b> cuboids" in probe.result[1]  # with span 0.5, Γ has reached κ_min half-way

# %% [markdown]
# ## Your own target function
#
# `kind` can also be any function `f(phi, kappa_max, kappa_min)`: `target_count`, `count_at_epoch` and the plots
# take such a callable. (Training reads the kind from its configuration, `Config.schedule`, which names one of
# the built-in kinds.) Here is a *step* schedule that halves the budget four times.

# %%
def halving(phi, kappa_max, kappa_min):
    return np.maximum(kappa_max * 0.5 ** np.floor(phi * 4), kappa_min)


vis.plot_schedules(k_max, k_min, EPOCHS, kinds=["half-cos", halving])

# %% [markdown]
# ## Implement it
#
# Two functions to write; each checker cell runs yours and the package's on random inputs (float64) and prints
# what differs (which case, the largest difference and where). A stub that still raises `NotImplementedError`
# is skipped with a message.
#
# **★ Half-cos.** Write the paper's default target function as a kind `f(phi, kappa_max, kappa_min)` (`phi` an
# array in [0, 1]): κ_min + (κ_max − κ_min)(cos(π/2 + π/2·φ) + 1). The checker compares it with
# `target_count(phi, "half-cos", κ_max, κ_min)`.

# %%
def my_half_cos(phi, kappa_max, kappa_min):
    raise NotImplementedError  # your code: return an array shaped like phi


# %%
from fine2coarse.course import check_exercise

rng = np.random.default_rng(1)
cases = [(rng.uniform(0, 1, 64), float(rng.integers(16, 257)), float(rng.integers(1, 16))) for _ in range(5)]
check_exercise(my_half_cos, lambda phi, a, b: target_count(phi, "half-cos", a, b), cases, name="my_half_cos")

# %% [markdown]
# **★★ The integer count.** Write `my_count(gamma, kappa_min, kappa_max)`: the integer number of cuboids L_abs asks
# for, from an array of real Γ values (round to nearest with halves up, then clamp to [κ_min, κ_max]). Beware of
# `np.round`: it rounds halves to even. The cases hold exact halves such as 42.5.

# %%
def my_count(gamma, kappa_min, kappa_max):
    raise NotImplementedError  # your code: an int64 array shaped like gamma


# %%
cases = [(np.concatenate([rng.uniform(0, 140, 60), [0.5, 7.5, 42.5, 127.5]]), 7, 128),
         (rng.integers(0, 60, 64) + 0.5, 10, 50), (rng.uniform(-5, 300, 64), 1, 256)]
check_exercise(my_count, integer_count, cases, name="my_count")

# %% [markdown]
# ## Departures from the paper
#
# What this lesson's code reads or adds where the paper is silent (the DECISION notes of the code):
#
# - **The integer count** (`schedules.integer_count`): the paper's L_abs needs an integer number of targets and
#   does not say how Γ is rounded. fine2coarse rounds to the nearest integer (halves up: floor(Γ + 0.5)), never
#   below κ_min and never above κ_max, so `exp`, whose formula ignores κ_min, still ends at κ_min or above.
# - **The schedule span** (`Config.schedule_span`): "1.0 is the paper (Gamma reaches kappa_min at the last
#   epoch). A smaller span lets Gamma fall over that fraction of training and then holds kappa_min, leaving the
#   final cuboids epochs to settle; short CPU runs need this (see the cpu preset)."
# - **Your own kind**: a callable kind is the package's addition; training names one of the paper's kinds (or
#   `constant`, the fixed-count baseline: Γ = κ_min throughout).

# %% [markdown]
# ## Summary
#
# - Γ(φ) is the number of cuboids training aims for at progress φ = epoch / epoch_max; it starts at κ_max
#   (reconstruction) and ends at κ_min (abstraction).
# - The paper compares linear, exp, cosine and half-cos; half-cos gives up cuboids early and settles late, and was best.
# - The abstraction loss needs an integer: fine2coarse rounds to nearest and clamps to [κ_min, κ_max].
#
# ## Exercises
#
# 1. ★ At which epoch does each of the four kinds first ask for at most 2·κ_min cuboids (κ_max = 128, κ_min = 7,
#    1000 epochs)? What does that say about how long the network trains with few cuboids?
# 2. ★★ The cost of a training epoch grows with the number of active cuboids. Compute the mean integer count over a
#    1000-epoch run for each kind, relative to training with κ_max cuboids throughout.
# 3. ★★ Write an "exp" variant that does end at κ_min: Γ = κ_min + (κ_max − κ_min)·((φ + 1)^−4 − 1/16)/(15/16).
#    Check Γ(0) and Γ(1) and plot it next to the paper's exp.
#
# Solutions: `notebooks/solutions/01_target_functions_solutions.py`.
