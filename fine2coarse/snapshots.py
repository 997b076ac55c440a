"""Snapshots of a training run: one shape's cuboids at a few epochs, as training goes from fine to coarse.

`scripts/make_checkpoints.py` records them beside each shipped checkpoint as `<name>.snapshots.json`:

    {"source": "...", "snapshots": [{"epoch": e, "target_count": k, "cuboids": [...], ...}, ...]}

where each snapshot is a `CuboidSet` JSON (all active latents, unmerged, with their gamma) plus the epoch
and the integer Gamma(phi) of that epoch. This module reads them and renders them as an animation.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from fine2coarse.cuboids import CuboidSet


def load_snapshots(path: str | Path) -> tuple[str, list[tuple[int, int, CuboidSet]]]:
    """(source, [(epoch, target_count, CuboidSet), ...] sorted by epoch) of a snapshots file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such snapshots file")
    try:
        d = json.loads(path.read_text())
        frames = [(int(s["epoch"]), int(s["target_count"]), CuboidSet.from_dict(s, source=f"{path} epoch {s['epoch']}"))
                  for s in d["snapshots"]]
    except (json.JSONDecodeError, KeyError, TypeError) as e:
        raise ValueError(f"{path}: not a snapshots file ({type(e).__name__}: {e})") from None
    if not frames:
        raise ValueError(f"{path}: holds no snapshot")
    return str(d.get("source", "")), sorted(frames, key=lambda f: f[0])


def render_gif(path: str | Path, gif: str | Path, points=None, fps: float = 3.0, window_size=(480, 420)) -> Path:
    """An animated GIF of the snapshots in `path`: per frame the cuboids with gamma > 0.5, coloured by global
    index, with the epoch, Gamma and the cuboid count; `points` (N, 3) of the shape are drawn as dots."""
    import imageio.v2 as imageio
    import pyvista as pv

    from fine2coarse.viz import cuboid_plotter

    _, frames = load_snapshots(path)
    gif = Path(gif)
    gif.parent.mkdir(parents=True, exist_ok=True)
    images = []
    for epoch, count, cs in frames:
        kept = cs.existing()
        pl = pv.Plotter(off_screen=True, window_size=list(window_size))
        cuboid_plotter(kept, plotter=pl, title=f"epoch {epoch}   Gamma {count}   cuboids {len(kept)}")
        if points is not None:
            pl.add_mesh(pv.PolyData(np.asarray(points, dtype=np.float64).reshape(-1, 3)), color="black",
                        point_size=2, render_points_as_spheres=True)
        pl.camera_position = [(1.1, 0.8, 1.5), (0, 0, 0), (0, 1, 0)]
        images.append(pl.screenshot(return_img=True))
        pl.close()
    images += [images[-1]] * int(2 * fps)  # rest on the final abstraction
    tmp = gif.with_name(gif.name + f".tmp{os.getpid()}.gif")
    imageio.mimsave(tmp, images, duration=1.0 / fps, loop=0)
    tmp.replace(gif)
    return gif
