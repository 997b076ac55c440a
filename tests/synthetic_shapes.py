"""A tiny in-memory collection of union-of-boxes shapes for network and training tests.

Each shape is a 'table': a top slab and four legs, with random proportions, in the normalised frame
(centred, inside [-0.5, 0.5]^3). Points are sampled with fine2coarse.geometry: surface points on the
boxes' surfaces but outside the other boxes, volume points uniform in the union. The item dict follows
ShapeDataset's: surface_points (N, 3), surface_normals (N, 3), surface_labels (N,), volume_points (Nv, 3),
index; set_epoch(e) resamples.
"""

from __future__ import annotations

import numpy as np
import torch

from fine2coarse import geometry


def table_boxes(rng: np.random.Generator):
    """Translation (5, 3) and half-size (5, 3) of an axis-aligned table: top + 4 legs."""
    w, d = rng.uniform(0.25, 0.35), rng.uniform(0.15, 0.25)
    h = rng.uniform(0.15, 0.25)
    top = rng.uniform(0.02, 0.04)
    leg = rng.uniform(0.02, 0.035)
    t = [[0.0, h, 0.0]]
    s = [[w, top, d]]
    for sx in (-1, 1):
        for sz in (-1, 1):
            t.append([sx * (w - leg), 0.0 - top / 2, sz * (d - leg)])
            s.append([leg, h - top / 2 + 0.001, leg])
    t, s = np.array(t), np.array(s)
    t[:, 1] -= (t[:, 1] + s[:, 1]).max() / 2 + (t[:, 1] - s[:, 1]).min() / 2
    return t, s


def sample_union(t: np.ndarray, s: np.ndarray, n_surface: int, n_volume: int, seed: int):
    """Surface points, their box labels and volume points of a union of axis-aligned boxes."""
    g = torch.Generator().manual_seed(seed)
    T = torch.as_tensor(t, dtype=torch.float64)[None]
    S = torch.as_tensor(s, dtype=torch.float64)[None]
    R = torch.tensor([1.0, 0, 0, 0], dtype=torch.float64).expand(1, len(t), 4)

    def strictly_inside_other(p, labels):
        local = (p[:, None, :] - T[0][None]).abs() - S[0][None]  # (P, M, 3)
        inside = (local < -1e-6).all(-1)
        inside[torch.arange(len(p)), labels] = False
        return inside.any(-1)

    surf, lab, vol = [], [], []
    area = geometry.surface_area(S)[0]
    while sum(len(x) for x in surf) < n_surface:
        p = geometry.sample_surface(R, T, S, 512, generator=g)[0]  # (M, 512, 3)
        w = (area / area.max()).numpy()
        for m in range(len(t)):
            keep = torch.rand(512, generator=g, dtype=torch.float64).numpy() < w[m]
            pm = p[m][torch.from_numpy(keep)]
            ok = ~strictly_inside_other(pm, torch.full((len(pm),), m))
            surf.append(pm[ok]), lab.append(torch.full((int(ok.sum()),), m))
    surf, lab = torch.cat(surf), torch.cat(lab)
    perm = torch.randperm(len(surf), generator=g)[:n_surface]
    surf, lab = surf[perm], lab[perm]
    vols = geometry.volume(S)[0]
    while sum(len(x) for x in vol) < n_volume:
        p = geometry.sample_volume(R, T, S, 512, generator=g)[0]
        for m in range(len(t)):
            keep = torch.rand(512, generator=g, dtype=torch.float64) < vols[m] / vols.max()
            pm = p[m][keep]
            # uniform in the union: keep a point only in the first box that contains it
            local = ((pm[:, None, :] - T[0][None]).abs() <= S[0][None]).all(-1)
            first = local.float().argmax(-1)
            vol.append(pm[first == m])
    vol = torch.cat(vol)
    vol = vol[torch.randperm(len(vol), generator=g)][:n_volume]
    return surf.float(), lab, vol.float()


class SyntheticTables(torch.utils.data.Dataset):
    def __init__(self, size: int = 8, num_points: int = 256, num_volume_points: int = 256, seed: int = 0):
        rng = np.random.default_rng(seed)
        self.boxes = [table_boxes(rng) for _ in range(size)]
        self.num_points, self.num_volume_points, self.seed = num_points, num_volume_points, seed
        self.epoch = 0
        self._cache = {}

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)

    def __len__(self) -> int:
        return len(self.boxes)

    def __getitem__(self, i: int) -> dict:
        key = (i, self.epoch)
        if key not in self._cache:
            t, s = self.boxes[i]
            surf, lab, vol = sample_union(t, s, self.num_points, self.num_volume_points,
                                          seed=self.seed * 7919 + i * 104729 + self.epoch)
            self._cache[key] = {
                "surface_points": surf,
                "surface_normals": torch.zeros_like(surf),
                "surface_labels": lab.long(),
                "volume_points": vol,
                "index": i,
            }
        return self._cache[key]
