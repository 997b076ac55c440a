"""One shape beside its cuboid abstraction: the picture `fine2coarse abstract --format png` writes.

    >>> pl = vis.abstraction_plotter((V, F), [("network", cs)], title="chair_a")             # doctest: +SKIP
    >>> pl = vis.abstraction_plotter(points, [("network", cs), ("refined", refined)])        # doctest: +SKIP

One row of panels, all through the one camera (`fine2coarse.vis.camera`) and at one scale (every panel frames
the union of the shape and every cuboid set, so a cuboid floating beside the shape shows as far away as it is,
and the panels can be compared box by box): the input (its mesh in one light colour, or its surface points when
there is no mesh), then one panel per cuboid set, coloured by global index (the one cuboid style), over a faint
copy of the input so that a part no cuboid covers, or a cuboid off the shape, is visible at a glance.
"""

from __future__ import annotations

import numpy as np

from fine2coarse.vis.camera import y_up
from fine2coarse.vis.scene import add_cuboids, add_points, new_plotter
from fine2coarse.vis.style import vtk_text

MESH_COLOR = "#c8c8c8"  # the input mesh (the cuboids carry the colours)
GHOST = {"color": "#9a9a9a", "opacity": 0.18}  # the input behind the cuboids


def _surface(shape):
    """pyvista.PolyData of a mesh (vertices (V, 3), faces (F, 3)), or None for points (N, 3)."""
    import pyvista as pv

    if isinstance(shape, tuple):
        V, F = (np.asarray(a) for a in shape)
        F = F.astype(np.int64).reshape(-1, 3)
        return pv.PolyData(V.astype(np.float64), np.hstack([np.full((len(F), 1), 3), F]).ravel())
    return None


def scene_bounds(points, cuboid_sets) -> list[float]:
    """(xmin, xmax, ymin, ymax, zmin, zmax) of points (N, 3) and the corners of every cuboid set."""
    pts = [np.asarray(points, dtype=np.float64).reshape(-1, 3)]
    for cs in cuboid_sets:
        if len(cs):
            pts.append(cs.to_trimesh().vertices)
    allp = np.concatenate(pts)
    lo, hi = allp.min(0), allp.max(0)
    return [lo[0], hi[0], lo[1], hi[1], lo[2], hi[2]]


def abstraction_plotter(shape, columns, title: str = "", cell=(360, 360), point_size: float = 3.0,
                        off_screen: bool | None = None):
    """A pyvista.Plotter with one row: `shape`, then one panel per (label, CuboidSet) of `columns`.

    shape: a mesh (vertices (V, 3), faces (F, 3)) or surface points (N, 3), in the cuboids' frame (y up).
    Titles: `title` over the shape, "label: M cuboids" over each set.
    """
    columns = list(columns)
    mesh = _surface(shape)
    points = np.asarray(mesh.points if mesh is not None else shape, dtype=np.float64).reshape(-1, 3)
    bounds = scene_bounds(points, [cs for _, cs in columns])
    pl = new_plotter((1, 1 + len(columns)), (cell[0] * (1 + len(columns)), cell[1]), off_screen)

    def draw_shape(ghost: bool):
        if mesh is not None:
            pl.add_mesh(mesh, **(GHOST if ghost else {"color": MESH_COLOR}))
        elif ghost:
            add_points(pl, points[::2], color=GHOST["color"], size=max(1.0, point_size - 1))
        else:
            add_points(pl, points, color="tan", size=point_size)

    def label(text: str):
        # pixel-placed text: one font size in every panel (a corner annotation scales with its text)
        pl.add_text(vtk_text(text), font_size=11, position=(8, cell[1] - 26))

    def frame():
        y_up(pl)
        pl.reset_camera(bounds=bounds)

    pl.subplot(0, 0)
    draw_shape(ghost=False)
    label(title or ("mesh" if mesh is not None else "surface points"))
    frame()
    for c, (name, cs) in enumerate(columns, start=1):
        pl.subplot(0, c)
        draw_shape(ghost=True)
        add_cuboids(pl, cs)
        n = len(cs)
        label(f"{name}: {n} cuboid{'s' if n != 1 else ''}" if name else f"{n} cuboids")
        frame()
    return pl
