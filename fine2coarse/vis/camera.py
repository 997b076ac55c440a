"""The one camera of the toolkit's 3D pictures: from the front-right-top, +y up.

+y is the up axis of every prepared shape (the dataset contract, `fine2coarse.data.normalize`); PyVista's "iso"
view is z-up and shows y-up shapes lying on their back. Every picture (notebooks, command PNGs, the demo report,
the training GIF) calls `y_up` after adding its meshes; a subplot grid calls it once per subplot.

    >>> from fine2coarse.vis import y_up
    >>> y_up(plotter)                 # the default view of a prepared (y-up) shape    # doctest: +SKIP
    >>> y_up(plotter, up="z")         # the same view of a z-up mesh (e.g. before `prepare --up z`)  # doctest: +SKIP
"""

from __future__ import annotations

# (position, focal point, view up). The position sets only the direction: `reset_camera` then fits the scene.
Y_UP_CAMERA = [(1.3, 1.0, 1.8), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0)]
# The same view of a z-up scene: Y_UP_CAMERA turned by the rotation that takes +z to +y (x, y, z) -> (x, -z, y).
Z_UP_CAMERA = [(1.3, -1.8, 1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)]


def camera_for(up: str = "y") -> list[tuple[float, float, float]]:
    """The camera (position, focal point, view up) for scenes whose up axis is `up` ("y" or "z")."""
    if up == "y":
        return Y_UP_CAMERA
    if up == "z":
        return Z_UP_CAMERA
    raise ValueError(f"up = {up!r}: expected 'y' or 'z'")


def y_up(plotter, camera=None, up: str = "y"):
    """Point the plotter's (current subplot's) camera from the front-right-top with `up` up, and fit the scene.

    camera: an explicit (position, focal point, view up); default `camera_for(up)`. Returns the plotter.
    """
    camera = camera_for(up) if camera is None else camera
    plotter.camera_position = [tuple(c) for c in camera]
    plotter.reset_camera()
    return plotter
