"""3D scenes (PyVista, imported inside the functions): plotters, cuboids, point clouds, hand-made cuboid sets.

    >>> from fine2coarse import vis
    >>> vis.cuboid_plotter(cuboid_set, points=xyz).show()      # cuboids coloured by global index, y up
    >>> pl = vis.new_plotter((1, 2)); vis.add_cuboids(pl, cs); vis.add_points(pl, xyz, size=3)

Every helper draws with the one style of `fine2coarse.vis.style` and `cuboid_plotter` looks through the one camera
of `fine2coarse.vis.camera`.
"""

from __future__ import annotations

import numpy as np

from fine2coarse.vis.camera import y_up
from fine2coarse.vis.style import EDGE_FEATURE_ANGLE, EDGE_STYLE, POINT_COLOR, POINT_SIZE, POINT_STYLE, vtk_text


def new_plotter(shape=(1, 1), window_size=(640, 480), off_screen: bool | None = None, border: bool = False):
    """A pyvista.Plotter with `shape` (rows, columns) subplots, off screen where PYVISTA_OFF_SCREEN says so (or as
    `off_screen` asks)."""
    import pyvista as pv

    off = pv.OFF_SCREEN if off_screen is None else off_screen
    return pv.Plotter(shape=tuple(shape), window_size=list(window_size), border=border, off_screen=off)


def add_cuboid_edges(plotter, mesh):
    """The 12 box edges of each cuboid of a cuboid mesh (`geometry.to_pyvista`), in the one edge style."""
    edges = mesh.extract_feature_edges(feature_angle=EDGE_FEATURE_ANGLE, boundary_edges=False,
                                       non_manifold_edges=False, manifold_edges=False)
    if edges.n_points:
        plotter.add_mesh(edges, **EDGE_STYLE)
    return plotter


def add_cuboids(plotter, cuboids, color=None, opacity: float = 1.0, show_edges: bool = True):
    """A CuboidSet's faces (coloured by global index, or one `color`) and their edges. Empty sets draw nothing."""
    if len(cuboids) == 0:
        return plotter
    mesh = cuboids.to_pyvista()
    if color is None:
        plotter.add_mesh(mesh, scalars="rgba", rgb=True, opacity=opacity)
    else:
        plotter.add_mesh(mesh, color=color, opacity=opacity)
    if show_edges:
        add_cuboid_edges(plotter, mesh)
    return plotter


def add_points(plotter, xyz, color=None, scalars=None, rgb: bool = False, size: float = POINT_SIZE, cmap=None,
               clim=None, name: str = "value"):
    """Points (N, 3) in the one point-cloud style: one colour, or coloured by `scalars` (N,) through `cmap`, or
    RGB (N, 3) uint8 with rgb=True."""
    import pyvista as pv

    cloud = pv.PolyData(np.asarray(xyz, dtype=np.float64).reshape(-1, 3))
    kw = dict(point_size=size, **POINT_STYLE)
    if scalars is None:
        plotter.add_mesh(cloud, color=POINT_COLOR if color is None else color, **kw)
    else:
        cloud.point_data[name] = np.asarray(scalars)
        plotter.add_mesh(cloud, scalars=name, rgb=rgb, cmap=cmap, clim=clim, **kw)
    return plotter


def _cuboid_arrays(cuboids, index=None):
    """(rotation (M, 4), translation (M, 3), half_size (M, 3), index (M,)) as numpy from a CuboidSet,
    a (rotation, translation, half_size[, index]) tuple of arrays/tensors shaped (M, .) or (1, M, .)."""
    if hasattr(cuboids, "rotation") and hasattr(cuboids, "half_size"):
        r, t, s = cuboids.rotation, cuboids.translation, cuboids.half_size
        index = cuboids.index if index is None else index
    else:
        if len(cuboids) not in (3, 4):
            raise ValueError("cuboid_plotter: expected a CuboidSet or (rotation, translation, half_size[, index])")
        r, t, s = cuboids[:3]
        if len(cuboids) == 4 and index is None:
            index = cuboids[3]

    def arr(a, width):
        a = a.detach().cpu().numpy() if hasattr(a, "detach") else np.asarray(a)
        if a.ndim == 3:
            if a.shape[0] != 1:
                raise ValueError(f"cuboid_plotter: expected one shape (batch size 1), got shape {a.shape}")
            a = a[0]
        return a.reshape(-1, width).astype(np.float64)

    r, t, s = arr(r, 4), arr(t, 3), arr(s, 3)
    idx = np.arange(len(r)) if index is None else np.asarray(index.detach() if hasattr(index, "detach") else index)
    return r, t, s, idx.reshape(-1).astype(np.int64)


def cuboid_plotter(
    cuboids,
    points=None,
    index=None,
    plotter=None,
    opacity: float = 1.0,
    show_edges: bool = True,
    point_color: str = POINT_COLOR,
    point_size: float = 4.0,
    point_scalars=None,
    labels: bool = False,
    window_size: tuple[int, int] = (640, 480),
    off_screen: bool | None = None,
    title: str | None = None,
):
    """A pyvista.Plotter showing cuboids coloured by their global index (geometry.index_colors), y up.

    cuboids: a CuboidSet or (rotation, translation, half_size[, index]) arrays or tensors, (M, .) or (1, M, .).
    points: optional (N, 3) points (or (1, N, 3)), e.g. the input surface point cloud, drawn as dots;
    point_scalars (N,) colours them with a colour map instead. labels: write each cuboid's index at its centre.
    The same index always gets the same colour, so cuboids of different shapes that come from the same
    latent l_c^m look alike. Returns the plotter; call ``.show()`` (notebooks) or `plotter_png` (files).
    """
    from fine2coarse.geometry import to_pyvista

    r, t, s, idx = _cuboid_arrays(cuboids, index)
    if plotter is None:
        plotter = new_plotter(window_size=window_size, off_screen=off_screen)
    if len(r):
        mesh = to_pyvista(r, t, s, idx)
        plotter.add_mesh(mesh, scalars="rgba", rgb=True, opacity=opacity)
        if show_edges:
            add_cuboid_edges(plotter, mesh)
        if labels:
            plotter.add_point_labels(t, [str(i) for i in idx], font_size=12, shape_opacity=0.4, always_visible=True)
    if points is not None:
        p = points.detach().cpu().numpy() if hasattr(points, "detach") else np.asarray(points)
        add_points(plotter, p, color=point_color, scalars=None if point_scalars is None else
                   np.asarray(point_scalars).reshape(-1), size=point_size)
    if title:
        plotter.add_text(vtk_text(title), font_size=10)
    y_up(plotter)
    return plotter


def axis_angle(axis, degrees: float) -> np.ndarray:
    """Unit quaternion (w, x, y, z) (4,) of a rotation by `degrees` about `axis` (3,)."""
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    half = np.radians(degrees) / 2
    return np.r_[np.cos(half), np.sin(half) * axis]


def box_set(centres, halves, quats=None, existence=None, index=None):
    """Hand-made cuboids for the lessons: `CuboidSet.from_boxes` under the lessons' short names (centres (M, 3),
    half sizes (M, 3), quaternions (M, 4), default identity; existence default 1; indices default 0..M-1)."""
    from fine2coarse.cuboids import CuboidSet

    return CuboidSet.from_boxes(np.asarray(centres, dtype=float).reshape(-1, 3), np.asarray(halves, dtype=float),
                                quats, existence, index)
