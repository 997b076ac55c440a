"""Pictures for the downstream tasks (PyVista; imported inside the functions).

Every function returns a `pyvista.Plotter` (off screen where PYVISTA_OFF_SCREEN says so, or as
`off_screen` asks); call `.show()` in a notebook or `fine2coarse.viz.save_png(plotter, path)` to write a PNG.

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

# A small qualitative palette (RGB 0..1) for groups and part labels; cycled when there are more.
PALETTE = np.array(
    [
        [0.89, 0.10, 0.11], [0.22, 0.49, 0.72], [0.30, 0.69, 0.29], [0.60, 0.31, 0.64], [1.00, 0.50, 0.00],
        [0.65, 0.34, 0.16], [0.97, 0.51, 0.75], [0.10, 0.75, 0.80], [0.74, 0.74, 0.13], [0.40, 0.40, 0.40],
    ]
)
SINGLE = np.array([0.80, 0.80, 0.80])  # a cuboid that is symmetric to nothing


def palette(i: int) -> np.ndarray:
    return PALETTE[int(i) % len(PALETTE)]


def _plotter(shape, window_size, off_screen=None):
    import pyvista as pv

    off = pv.OFF_SCREEN if off_screen is None else off_screen
    return pv.Plotter(shape=shape, window_size=list(window_size), border=False, off_screen=off)


def _add_cuboids(pl, cuboids: CuboidSet, color=None, opacity: float = 1.0):
    """Cuboid faces (coloured by global index, or one colour) and their 12 edges in black."""
    if len(cuboids) == 0:
        return
    poly = cuboids.to_pyvista()
    if color is None:
        pl.add_mesh(poly, scalars="rgba", rgba=True, opacity=opacity)
    else:
        pl.add_mesh(poly, color=color, opacity=opacity)
    edges = poly.extract_feature_edges(boundary_edges=False, non_manifold_edges=False, feature_angle=45,
                                       manifold_edges=False)
    if edges.n_points:
        pl.add_mesh(edges, color="black", line_width=1)


def _camera(pl, up: str = "y"):
    pl.camera_position = "iso"
    if up == "y":
        pl.camera.up = (0.0, 1.0, 0.0)
        pl.camera.position = (1.2, 0.9, 1.6)
        pl.camera.focal_point = (0.0, 0.0, 0.0)
    pl.reset_camera()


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
    import pyvista as pv

    pl = _plotter((1, 1), window_size, off_screen)
    for g, members in enumerate(result.groups):
        color = palette(g) if len(members) > 1 else SINGLE
        for m in members:
            _add_cuboids(pl, result.cuboids.subset([m]), color=color, opacity=0.35)
            if points and len(result.part_points[m]):
                pl.add_mesh(pv.PolyData(result.part_points[m]), color=color, point_size=5,
                            render_points_as_spheres=True)
    _camera(pl, up)
    return pl


def segmentation_view(points: np.ndarray, labels: np.ndarray, part_names: Sequence[str] | None = None,
                      window_size=(420, 420), up: str = "y", title: str | None = None,
                      off_screen: bool | None = None):
    """A point cloud coloured by part label (-1 black), with a legend of the part names."""
    import pyvista as pv

    labels = np.asarray(labels)
    pl = _plotter((1, 1), window_size, off_screen)
    legend = []
    for lbl in sorted(set(labels.tolist())):
        color = palette(lbl) if lbl >= 0 else np.zeros(3)
        pl.add_mesh(pv.PolyData(np.asarray(points)[labels == lbl]), color=color, point_size=5,
                    render_points_as_spheres=True)
        name = part_names[lbl] if (part_names is not None and lbl >= 0) else ("unknown" if lbl < 0 else str(lbl))
        legend.append([name, color])
    if legend:
        pl.add_legend(legend, bcolor=None, size=(0.25, 0.25))
    if title:
        pl.add_text(title, font_size=9, position="upper_edge")
    _camera(pl, up)
    return pl
