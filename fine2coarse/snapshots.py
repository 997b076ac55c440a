"""Snapshots of a training run: one shape's cuboids at a few epochs, as training goes from fine to coarse.

`SnapshotRecorder` records them during training (the `on_epoch_end` callback of `fine2coarse.train.train`;
`fine2coarse train --snapshots K`); `scripts/make_checkpoints.py` ships them beside each checkpoint as
`<name>.snapshots.json`:

    {"source": "...", "snapshots": [{"epoch": e, "target_count": k, "cuboids": [...], ...}, ...]}

where each snapshot is a `CuboidSet` JSON (all active latents, unmerged, with their gamma) plus the epoch
and the integer Gamma(phi) of that epoch. This module records, reads and animates them.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from fine2coarse.cuboids import CuboidSet


def snapshot_epochs(epochs: int, count: int) -> set[int]:
    """`count` epochs spread evenly over 0 .. epochs-1, the first and the last included."""
    if count < 1:
        raise ValueError(f"snapshots: count must be >= 1, got {count}")
    if count == 1:
        return {epochs - 1}
    return {round(i * (epochs - 1) / (count - 1)) for i in range(count)}


class SnapshotRecorder:
    """on_epoch_end callback of `train`: the cuboids of one shape at a few epochs, written to `path`.

    points (N, 3): the shape's surface points (the network's input); source: its name in the file.
    epochs: the epochs to record. The file is rewritten atomically after every snapshot. resume=True (for a
    resumed run) extends an existing file, so the snapshots already taken are kept; resume=False starts empty.
    """

    def __init__(self, path: str | Path, points, source: str, epochs: set[int], resume: bool = False):
        self.path, self.epochs, self.source = Path(path), set(epochs), source
        self.points = np.asarray(points, dtype=np.float32)
        if self.points.ndim != 2 or self.points.shape[1] != 3:
            raise ValueError(f"snapshots: points must be (N, 3), got {self.points.shape}")
        self.items = list(_read(self.path)["snapshots"]) if resume and self.path.is_file() else []

    @classmethod
    def first_test_shape(cls, path: str | Path, data: str | Path, cfg, category: str | None = None,
                         count: int = 7, resume: bool = False, train_shapes: int | None = None) -> "SnapshotRecorder":
        """A recorder of the first shape of the test split of the prepared dataset `data`, at `count` epochs
        of a run on `train_shapes` training shapes (default: the training split of `data`)."""
        from fine2coarse.data.dataset import ShapeDataset

        ds = ShapeDataset(data, split="test", num_points=cfg.num_points, num_volume_points=16, train=False,
                          seed=cfg.seed, category=category)
        if len(ds) == 0:
            raise ValueError(f"{data}: no test shape{f' of category {category}' if category else ''} "
                             "to take snapshots of")
        from fine2coarse.train import plan_budget

        n_train = train_shapes if train_shapes is not None else len(ShapeDataset(
            data, split="train", num_points=cfg.num_points, num_volume_points=16, train=False, seed=cfg.seed,
            category=category))
        epochs = plan_budget(cfg, n_train).epochs if n_train else cfg.epochs
        return cls(path, ds[0]["surface_points"].numpy(), ds.records[0]["source"], snapshot_epochs(epochs, count),
                   resume=resume)

    def __call__(self, epoch: int, model, record: dict) -> None:
        if epoch not in self.epochs:
            return
        from fine2coarse.inference import predict_cuboid_sets

        was = model.training
        cs = predict_cuboid_sets(model, [self.points], sources=[self.source])[0]
        model.train(was)
        self.items = [s for s in self.items if s["epoch"] != epoch]
        self.items.append({"epoch": epoch, "target_count": record["target_count"], **cs.to_dict()})
        from fine2coarse.files import atomic_write_json

        atomic_write_json(self.path, {"source": self.source, "snapshots": sorted(self.items, key=lambda s: s["epoch"])})


def _read(path: Path) -> dict:
    """The JSON of a snapshots file, with a clear error when it is not one."""
    try:
        d = json.loads(path.read_text())
        if not isinstance(d.get("snapshots"), list):
            raise KeyError("snapshots")
        return d
    except (json.JSONDecodeError, KeyError, TypeError, AttributeError) as e:
        raise ValueError(f"{path}: not a snapshots file ({type(e).__name__}: {e})") from None


def load_snapshots(path: str | Path) -> tuple[str, list[tuple[int, int, CuboidSet]]]:
    """(source, [(epoch, target_count, CuboidSet), ...] sorted by epoch) of a snapshots file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such snapshots file")
    d = _read(path)
    try:
        frames = [(int(s["epoch"]), int(s["target_count"]), CuboidSet.from_dict(s, source=f"{path} epoch {s['epoch']}"))
                  for s in d["snapshots"]]
    except (KeyError, TypeError) as e:
        raise ValueError(f"{path}: not a snapshots file ({type(e).__name__}: {e})") from None
    if not frames:
        raise ValueError(f"{path}: holds no snapshot")
    return str(d.get("source", "")), sorted(frames, key=lambda f: f[0])


def render_gif(path: str | Path, gif: str | Path, points=None, fps: float = 3.0, window_size=(480, 420)) -> Path:
    """An animated GIF of the snapshots in `path`: per frame the cuboids with gamma > 0.5, coloured by global
    index, with the epoch, Gamma and the cuboid count; `points` (N, 3) of the shape are drawn as dots."""
    import imageio.v2 as imageio
    import pyvista as pv

    from fine2coarse.vis import add_points, cuboid_plotter, y_up

    _, frames = load_snapshots(path)
    gif = Path(gif)
    gif.parent.mkdir(parents=True, exist_ok=True)
    images = []
    for epoch, count, cs in frames:
        kept = cs.existing()
        pl = pv.Plotter(off_screen=True, window_size=list(window_size))
        cuboid_plotter(kept, plotter=pl, title=f"epoch {epoch}   Gamma {count}   cuboids {len(kept)}")
        if points is not None:
            add_points(pl, points, size=2)
        y_up(pl)
        images.append(pl.screenshot(return_img=True))
        pl.close()
    images += [images[-1]] * int(2 * fps)  # rest on the final abstraction
    from fine2coarse.files import atomic_path

    with atomic_path(gif, suffix=".gif") as tmp:
        imageio.mimsave(tmp, images, duration=1.0 / fps, loop=0)
    return gif
