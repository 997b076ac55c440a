"""views.py
--------
PyVista pictures of shape collections: meshes coloured by part, and labelled point samples.
(PyVista is imported inside the functions, so `import fine2coarse.data` does not need it.)
"""

from __future__ import annotations

import numpy as np

from fine2coarse.vis import add_points, new_plotter, vtk_text, y_up  # the one style and y-up camera

PART_CMAP = "tab10"  # part id k gets colour k of tab10 (ids 0..9); -1 (unknown) is grey


def part_colors(labels) -> np.ndarray:
    """RGB uint8 (K, 3) for part ids (K,); -1 -> grey."""
    import matplotlib

    cmap = matplotlib.colormaps[PART_CMAP]
    labels = np.asarray(labels)
    rgb = (np.array([cmap(int(k) % 10)[:3] for k in range(10)]) * 255).astype(np.uint8)
    out = np.full((len(labels), 3), 160, dtype=np.uint8)
    known = labels >= 0
    out[known] = rgb[labels[known] % 10]
    return out


def mesh_polydata(vertices, faces, face_labels=None):
    """pyvista.PolyData of a triangle mesh, with cell colours 'rgb' from the part labels."""
    import pyvista as pv

    F = np.asarray(faces, dtype=np.int64)
    poly = pv.PolyData(np.asarray(vertices, np.float64), np.hstack([np.full((len(F), 1), 3), F]).ravel())
    if face_labels is not None:
        poly.cell_data["rgb"] = part_colors(face_labels)
    return poly


def collection_plotter(shapes, columns: int = 4, window_size=None, off_screen=None, titles=None):
    """A grid of LabelledMeshes (generators.generate_shape) coloured by part, y up. -> pyvista.Plotter."""
    shapes = list(shapes)
    rows = (len(shapes) + columns - 1) // columns
    window_size = window_size or (260 * columns, 240 * rows)
    pl = new_plotter((rows, columns), window_size, off_screen)
    for k, s in enumerate(shapes):
        pl.subplot(k // columns, k % columns)
        pl.add_mesh(mesh_polydata(s.vertices, s.faces, s.face_labels), scalars="rgb", rgb=True)
        pl.add_text(vtk_text(titles[k] if titles else f"{s.category} {s.index}: {s.subtype}"), font_size=8)
        y_up(pl)
    return pl


def points_plotter(points, labels=None, color="steelblue", point_size: float = 5.0, plotter=None,
                   window_size=(520, 420), off_screen=None, title=None):
    """Points (N, 3), coloured by part id when `labels` (N,) is given, y up. -> pyvista.Plotter."""
    pl = plotter or new_plotter(window_size=window_size, off_screen=off_screen)
    if labels is not None:
        add_points(pl, points, scalars=part_colors(labels), rgb=True, size=point_size, name="rgb")
    else:
        add_points(pl, points, color=color, size=point_size)
    if title:
        pl.add_text(vtk_text(title), font_size=10)
    y_up(pl)
    return pl
