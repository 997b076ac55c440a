"""augment.py
----------
Training-time augmentation that keeps the canonical frame (y up, front towards +z), beyond the paper.

A real collection of 50 shapes is small; the network sees each shape hundreds of times in a run. Every
time, the shape (its surface samples X_S and volume samples X_V together) is moved by one linear map

    A = R_y(theta) . M . S        x' = A x,   then re-normalised (below)

- S = diag(s_x, s_y, s_z): anisotropic scale, log s_i uniform in [-log(1 + scale), log(1 + scale)];
  a wider chair, a taller table. The up axis stays the up axis (S is diagonal).
- M = diag(-1, 1, 1) with probability `mirror`, else the identity: the left-right mirror x -> -x, which
  keeps up (y) and front (+z). Most furniture, aircraft and bodies are nearly mirror symmetric.
- R_y(theta): a rotation about the up axis y by theta uniform in [-rotate, rotate] degrees (small: the
  canonical front stays the front).

Re-normalisation: the moved samples are shifted and scaled so that the bounding box of all of them has
the centre and diagonal it had before the move, so every augmented shape keeps the dataset's contract
(unit bounding-box diagonal, centred at the origin) as well as the stored samples do, and A = identity
changes nothing. A is linear and invertible, so a point inside the shape stays inside the
moved shape: X_V stays a set of inside points for L_vol.

Seeded: one generator per shape and epoch, `numpy.random.default_rng([seed, epoch, index, 0xA06])`, so a
resumed run sees the same augmentations as an uninterrupted one.

Shapes: points (B, N, 3) and (B, Nv, 3) for a batch, or (N, 3) for one shape; A (B, 3, 3) or (3, 3).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

AUGMENT_STREAM = 0xA06  # keeps the augmentation draws apart from the other seeded streams


@dataclass(frozen=True)
class Augmentation:
    """The ranges of the three frame-keeping transforms (0 everywhere: no augmentation)."""

    scale: float = 0.0  # s_i in [1 / (1 + scale), 1 + scale], log-uniform
    mirror: float = 0.0  # probability of x -> -x
    rotate: float = 0.0  # degrees, |theta| <= rotate

    def __post_init__(self):
        if not (0.0 <= self.scale <= 10.0):
            raise ValueError(f"augment_scale {self.scale}: expected a value in [0, 10]")
        if not (0.0 <= self.mirror <= 1.0):
            raise ValueError(f"augment_mirror {self.mirror}: expected a probability in [0, 1]")
        if not (0.0 <= self.rotate <= 180.0):
            raise ValueError(f"augment_rotate {self.rotate}: expected degrees in [0, 180]")

    @property
    def active(self) -> bool:
        return self.scale > 0 or self.mirror > 0 or self.rotate > 0

    @classmethod
    def from_config(cls, cfg) -> "Augmentation":
        return cls(scale=cfg.augment_scale, mirror=cfg.augment_mirror, rotate=cfg.augment_rotate)


def rotation_y(theta: float) -> np.ndarray:
    """R_y(theta) (3, 3): rotation about the up axis y by theta radians (z towards x for theta > 0)."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def mirror_x() -> np.ndarray:
    """M = diag(-1, 1, 1): the left-right mirror x -> -x."""
    return np.diag([-1.0, 1.0, 1.0])


def draw_transform(aug: Augmentation, rng: np.random.Generator) -> np.ndarray:
    """One A = R_y(theta) M S (3, 3) from `rng` (always draws the same number of values)."""
    u = rng.uniform(-1.0, 1.0, size=3)
    flip = rng.random() < aug.mirror
    t = rng.uniform(-1.0, 1.0)
    S = np.diag(np.exp(u * np.log1p(aug.scale)))
    M = mirror_x() if flip else np.eye(3)
    R = rotation_y(np.deg2rad(aug.rotate) * t)
    return R @ M @ S


def shape_generator(seed: int, epoch: int, index: int) -> np.random.Generator:
    return np.random.default_rng([seed, epoch, index, AUGMENT_STREAM])


def apply_transform(A, surface: torch.Tensor, volume: torch.Tensor | None = None):
    """x' = A x for the surface (and volume) samples, re-normalised to the joint bounding box they had.

    A (3, 3) or (B, 3, 3); surface (N, 3) or (B, N, 3); volume (Nv, 3) / (B, Nv, 3) or None.
    Returns (surface', volume') with the input's dtype and device.
    """
    single = surface.dim() == 2
    xs = surface.unsqueeze(0) if single else surface
    xv = None if volume is None else (volume.unsqueeze(0) if single else volume)
    A = torch.as_tensor(np.asarray(A), dtype=xs.dtype, device=xs.device)
    A = A.unsqueeze(0) if A.dim() == 2 else A
    ys = xs @ A.transpose(1, 2)
    yv = None if xv is None or xv.shape[1] == 0 else xv @ A.transpose(1, 2)
    c0, d0 = _box(xs if xv is None or xv.shape[1] == 0 else torch.cat([xs, xv], dim=1))
    c1, d1 = _box(ys if yv is None else torch.cat([ys, yv], dim=1))
    ys = (ys - c1) * (d0 / d1) + c0
    if yv is not None:
        yv = (yv - c1) * (d0 / d1) + c0
    elif xv is not None:
        yv = xv
    if single:
        return ys[0], (None if yv is None else yv[0])
    return ys, yv


def _box(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Centre (B, 1, 3) and diagonal length (B, 1, 1) of the bounding box of x (B, N, 3)."""
    lo, hi = x.amin(1, keepdim=True), x.amax(1, keepdim=True)
    return (lo + hi) / 2, (hi - lo).norm(dim=2, keepdim=True).clamp_min(1e-12)


def augment_batch(aug: Augmentation, surface: torch.Tensor, volume: torch.Tensor, seed: int, epoch: int,
                  indices: list[int]) -> tuple[torch.Tensor, torch.Tensor]:
    """Augment a batch (B, N, 3), (B, Nv, 3) of the shapes `indices` at `epoch` (seeded per shape)."""
    if not aug.active:
        return surface, volume
    A = np.stack([draw_transform(aug, shape_generator(seed, epoch, i)) for i in indices])
    return apply_transform(A, surface, volume)
