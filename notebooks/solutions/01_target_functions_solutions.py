# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 01 · Target functions Γ(φ): solutions

# %% tags=["parameters"]
import os

FAST = os.environ.get("F2C_FAST", "0") == "1"

# %%
import numpy as np

from fine2coarse import viz
from fine2coarse.schedules import count_at_epoch, target_count

K_MAX, K_MIN, EPOCHS = 128, 7, 1000
PAPER_KINDS = ("linear", "exp", "cosine", "half-cos")

# %% [markdown]
# ## 1. When does each kind reach 2·κ_min?

# %%
for kind in PAPER_KINDS:
    counts = np.array([count_at_epoch(e, EPOCHS, kind, K_MAX, K_MIN) for e in range(EPOCHS + 1)])
    first = int(np.argmax(counts <= 2 * K_MIN)) if (counts <= 2 * K_MIN).any() else None
    print(f"{kind:9s} first epoch with <= {2 * K_MIN} cuboids: {first}")

# %% [markdown]
# exp gets there first (it falls fastest), then half-cos; linear and cosine only near the very end. With half-cos the
# network spends roughly the last half of training with few cuboids and can settle on them; with linear the target
# keeps moving until the last epochs (the paper's explanation of linear's weaker result).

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
viz.plot_schedules(K_MAX, K_MIN, EPOCHS, kinds=["exp", exp_to_min])
