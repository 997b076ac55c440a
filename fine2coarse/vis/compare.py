"""Methods side by side: one subplot per method's cuboids of one shape, with its Num, CD and IoU in the title."""

from __future__ import annotations

from typing import Mapping

from fine2coarse.vis.scene import cuboid_plotter, new_plotter


def methods_plotter(sets: Mapping, shape: dict, title: str = "", seed: int = 0, cell=(260, 280), every: int = 4,
                    opacity: float = 0.55, point_size: float = 2.0, off_screen: bool | None = True, plotter=None):
    """A pyvista.Plotter with one column per method: its cuboids over every `every`-th surface point of `shape`.

    sets: {method: CuboidSet} (e.g. `fine2coarse.course.methods_of`); shape: a prepared shape (its
    ``surface_points`` (N, 3)); each title carries `metrics.shape_metrics(cuboids, shape, seed)`.
    plotter: draw into this plotter (one row of len(sets) subplots, e.g. a `LiveScene`'s) instead of a new one.
    """
    from fine2coarse.metrics import shape_metrics

    pl = plotter if plotter is not None else new_plotter((1, len(sets)), (cell[0] * len(sets), cell[1]),
                                                          off_screen=off_screen)
    if pl.shape != (1, len(sets)):
        raise ValueError(f"methods_plotter: the plotter has subplots {pl.shape}, expected (1, {len(sets)})")
    for k, (name, cs) in enumerate(sets.items()):
        pl.subplot(0, k)
        m = shape_metrics(cs, shape, seed=seed)
        cuboid_plotter(cs, points=shape["surface_points"][::every], plotter=pl, opacity=opacity, point_size=point_size,
                       title=f"{name}\nNum {m['num']} CD {m['cd']:.3f} IoU {100 * m['iou']:.0f}%")
    if title:
        pl.subplot(0, 0)
        pl.add_text(title, position="lower_left", font_size=8)
    return pl
