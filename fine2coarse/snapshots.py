"""Snapshots of a training run: the abstraction of a few fixed shapes as training goes from fine to coarse.

    >>> rec = SnapshotRecorder(points, every=5)            # points (S, N, 3), fixed shapes   # doctest: +SKIP
    >>> train(cfg, run, data=..., on_epoch_end=rec)        # records every 5th epoch          # doctest: +SKIP
    >>> rec.save(run / "snapshots.npz"); render_gif(load_snapshots(...), "training.gif")     # doctest: +SKIP

A snapshot stores, for each fixed shape, every active latent's cuboid padded to kappa_max slots
(rotation (S, K, 4), translation (S, K, 3), half_size (S, K, 3), existence (S, K), zero existence for
slots of pruned latents), with the epoch, Gamma(phi) and the number of active latents.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import torch

from fine2coarse.cuboids import CuboidSet


class SnapshotRecorder:
    """An `on_epoch_end(epoch, model, record)` callback for `fine2coarse.train.train`.

    points: (S, N, 3) surface points of S fixed shapes in the normalised frame. every: record each k-th
    epoch (and the first and last). It runs the network in eval mode without gradients and restores the
    training mode, and uses no random numbers, so a run with a recorder gives the same weights as without.
    """

    def __init__(self, points, every: int = 1):
        self.points = torch.as_tensor(np.asarray(points), dtype=torch.float32)
        if self.points.ndim != 3 or self.points.shape[-1] != 3:
            raise ValueError(f"SnapshotRecorder: expected points of shape (S, N, 3), got {tuple(self.points.shape)}")
        self.every = max(1, int(every))
        self.frames: list[dict] = []

    @torch.no_grad()
    def __call__(self, epoch: int, model, record: dict) -> None:
        epochs = model.cfg.epochs
        if not (epoch % self.every == 0 or epoch == epochs - 1):  # epoch counts from 0
            return
        from fine2coarse.inference import predict

        was_training = model.training
        model.eval()
        try:
            dev = next(model.parameters()).device
            out = predict(model, self.points.to(dev))
        finally:
            model.train(was_training)
        K = model.cfg.kappa_max
        S = self.points.shape[0]
        idx = out["index"].cpu().numpy().astype(np.int64)
        frame = {
            "rotation": np.tile(np.array([1.0, 0, 0, 0], np.float32), (S, K, 1)),
            "translation": np.zeros((S, K, 3), np.float32),
            "half_size": np.full((S, K, 3), 1e-3, np.float32),
            "existence": np.zeros((S, K), np.float32),
        }
        for key in frame:
            frame[key][:, idx] = out[key].cpu().numpy()
        frame.update(epoch=int(epoch), target_count=float(record.get("target_gamma", np.nan)),
                     active_latents=int(len(idx)))
        self.frames.append(frame)

    def save(self, path: str | Path) -> Path:
        """Write all frames to one .npz (atomically)."""
        if not self.frames:
            raise ValueError("SnapshotRecorder.save: no snapshot was recorded")
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {k: np.stack([f[k] for f in self.frames]) for k in ("rotation", "translation", "half_size", "existence")}
        arrays.update({k: np.array([f[k] for f in self.frames]) for k in ("epoch", "target_count", "active_latents")})
        tmp = path.with_name(path.name + f".tmp{os.getpid()}.npz")
        np.savez_compressed(tmp, points=self.points.numpy(), **arrays)
        tmp.replace(path)
        return path


def load_snapshots(path: str | Path) -> dict:
    """The arrays of a snapshots file: points (S, N, 3), rotation (F, S, K, 4), ..., epoch (F,)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such snapshots file")
    with np.load(path) as z:
        need = ("points", "rotation", "translation", "half_size", "existence", "epoch")
        missing = [k for k in need if k not in z]
        if missing:
            raise ValueError(f"{path}: not a snapshots file (missing {missing})")
        return {k: z[k] for k in z.files}


def frame_cuboids(snap: dict, frame: int, shape: int = 0, threshold: float = 0.5) -> CuboidSet:
    """The existing cuboids (gamma > threshold) of one shape in one frame."""
    g = snap["existence"][frame, shape]
    cs = CuboidSet(snap["rotation"][frame, shape], snap["translation"][frame, shape], snap["half_size"][frame, shape],
                   g, np.arange(len(g)))
    return cs.existing(threshold)


def render_gif(snap: dict, path: str | Path, shape: int = 0, fps: float = 4.0, window_size=(480, 420)) -> Path:
    """An animated GIF of one shape's cuboids frame by frame, with epoch, Gamma and the cuboid count."""
    import imageio.v2 as imageio
    import pyvista as pv

    from fine2coarse.viz import cuboid_plotter

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    pts = snap["points"][shape]
    frames = []
    for f in range(len(snap["epoch"])):
        cs = frame_cuboids(snap, f, shape)
        title = f"epoch {int(snap['epoch'][f])}   Gamma {float(snap['target_count'][f]):.1f}   cuboids {len(cs)}"
        pl = pv.Plotter(off_screen=True, window_size=list(window_size))
        cuboid_plotter(cs, plotter=pl, title=title)
        pl.add_mesh(pv.PolyData(pts.astype(np.float64)), color="black", point_size=2, render_points_as_spheres=True)
        pl.camera_position = [(1.1, 0.8, 1.5), (0, 0, 0), (0, 1, 0)]
        frames.append(pl.screenshot(return_img=True))
        pl.close()
    frames += [frames[-1]] * int(2 * fps)  # rest on the final abstraction
    tmp = path.with_name(path.name + f".tmp{os.getpid()}.gif")
    imageio.mimsave(tmp, frames, duration=1.0 / fps, loop=0)
    tmp.replace(path)
    return path
