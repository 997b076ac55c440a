"""Pictures for the downstream tasks (PyVista; imported inside the functions).

Every function returns a `pyvista.Plotter` (off screen where PYVISTA_OFF_SCREEN says so, or as
`off_screen` asks); call `.show()` in a notebook or `fine2coarse.vis.save_png(plotter, path)` to write a PNG.
They draw with the one style and camera of `fine2coarse.vis`.

- `cluster_grid`: one column per cluster, a few of its shapes' cuboids below each other (the paper's
  clustering figure).
- `retrieval_rows`: per query a row: the query, then its top-k neighbours.
- `symmetry_view`: one shape's cuboids and points coloured by symmetry group.
- `segmentation_view`: a point cloud coloured by part label (co-segmentation).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from fine2coarse.cuboids import CuboidSet
from fine2coarse.vis.camera import y_up
from fine2coarse.vis.scene import add_cuboids, add_points, new_plotter
from fine2coarse.vis.style import PALETTE, SINGLE, palette  # noqa: F401  (re-exported: the downstream colours)


def _plotter(shape, window_size, off_screen=None):
    return new_plotter(shape, window_size, off_screen)


def _add_cuboids(pl, cuboids: CuboidSet, color=None, opacity: float = 1.0):
    """Cuboid faces (coloured by global index, or one colour) and their 12 edges (the one edge style)."""
    add_cuboids(pl, cuboids, color=color, opacity=opacity)


def _camera(pl, up: str = "y"):
    """The one camera (`fine2coarse.vis.camera`): y up for prepared shapes, `up="z"` for z-up scenes."""
    y_up(pl, up=up)


def cluster_grid(
    cuboid_sets: Sequence[CuboidSet], clusters: Sequence[int], per_cluster: int = 4, cell: int = 180,
    titles: Sequence[str] | None = None, up: str = "y", off_screen: bool | None = None,
):
    """A grid: column c shows up to `per_cluster` shapes of cluster c, coloured by global cuboid index."""
    clusters = np.asarray(clusters)
    ids = sorted(set(clusters.tolist()))
    if not ids:
        raise ValueError("cluster_grid: no shapes to show")
    rows = per_cluster
    pl = _plotter((rows, len(ids)), (cell * len(ids), cell * rows), off_screen)
    for col, c in enumerate(ids):
        members = np.flatnonzero(clusters == c)[:per_cluster]
        for row in range(rows):
            pl.subplot(row, col)
            if row < len(members):
                _add_cuboids(pl, cuboid_sets[members[row]])
                if row == 0:
                    label = titles[col] if titles else f"cluster {c}"
                    pl.add_text(label, font_size=8, position="upper_edge")
                _camera(pl, up)
    return pl


def retrieval_rows(
    cuboid_sets: Sequence[CuboidSet], queries: Sequence[int], neighbours: np.ndarray, cell: int = 160,
    labels: Sequence[str] | None = None, up: str = "y", off_screen: bool | None = None,
):
    """Per query one row: the query (first column), then its neighbours in order of distance."""
    neighbours = np.asarray(neighbours)
    k = neighbours.shape[1]
    pl = _plotter((len(queries), k + 1), (cell * (k + 1), cell * len(queries)), off_screen)
    for r, (q, row) in enumerate(zip(queries, neighbours)):
        for c, idx in enumerate([q, *row]):
            pl.subplot(r, c)
            _add_cuboids(pl, cuboid_sets[idx])
            text = "query" if c == 0 else f"#{c}"
            if labels is not None:
                text += f" {labels[idx]}"
            pl.add_text(text, font_size=7, position="upper_edge")
            _camera(pl, up)
    return pl


def symmetry_view(result, points: bool = True, window_size=(480, 480), up: str = "y", off_screen: bool | None = None):
    """A shape's kept cuboids (translucent) and their points X_m, coloured by symmetry group (groups of one grey).

    result: a `symmetry.SymmetryResult`.
    """

    pl = _plotter((1, 1), window_size, off_screen)
    for g, members in enumerate(result.groups):
        color = palette(g) if len(members) > 1 else SINGLE
        for m in members:
            _add_cuboids(pl, result.cuboids.subset([m]), color=color, opacity=0.35)
            if points and len(result.part_points[m]):
                add_points(pl, result.part_points[m], color=color, size=5)
    _camera(pl, up)
    return pl


def segmentation_view(points: np.ndarray, labels: np.ndarray, part_names: Sequence[str] | None = None,
                      window_size=(420, 420), up: str = "y", title: str | None = None,
                      off_screen: bool | None = None):
    """A point cloud coloured by part label (-1 black), with a legend of the part names."""

    labels = np.asarray(labels)
    pl = _plotter((1, 1), window_size, off_screen)
    legend = []
    for lbl in sorted(set(labels.tolist())):
        color = palette(lbl) if lbl >= 0 else np.zeros(3)
        add_points(pl, np.asarray(points)[labels == lbl], color=color, size=5)
        name = part_names[lbl] if (part_names is not None and lbl >= 0) else ("unknown" if lbl < 0 else str(lbl))
        legend.append([name, color])
    if legend:
        pl.add_legend(legend, bcolor=None, size=(0.25, 0.25))
    if title:
        pl.add_text(title, font_size=9, position="upper_edge")
    _camera(pl, up)
    return pl
