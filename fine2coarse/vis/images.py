"""Figures and images: matplotlib figures that display themselves, and PNG bytes of figures and plotters.

matplotlib, pyvista and imageio are imported inside the functions, so ``import fine2coarse`` works without them.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

_FIGURE_CLASS = None


def new_figure(figsize: tuple[float, float] = (6.4, 4.0), **kwargs):
    """A matplotlib Figure that is not registered with pyplot and shows itself as a PNG in notebooks.

    DECISION: plain `Figure` objects (no pyplot state, nothing to close, no double display by the inline
    backend) that carry their own `_repr_png_`, so a figure returned by a cell displays even when pyplot
    was never imported.
    """
    global _FIGURE_CLASS
    if _FIGURE_CLASS is None:
        from matplotlib.figure import Figure

        class NotebookFigure(Figure):
            def _repr_png_(self):
                return figure_png(self)

        _FIGURE_CLASS = NotebookFigure
    kwargs.setdefault("layout", "constrained")
    return _FIGURE_CLASS(figsize=figsize, **kwargs)


def figure_png(fig, dpi: int = 100) -> bytes:
    """A matplotlib Figure as PNG bytes."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def plotter_png(plotter, window_size: tuple[int, int] | None = None) -> bytes:
    """Render a pyvista.Plotter off screen and return PNG bytes (the plotter stays usable)."""
    import imageio.v3 as iio

    img = plotter.screenshot(None, return_img=True, window_size=window_size)
    return iio.imwrite("<bytes>", np.asarray(img), extension=".png")


def to_png(obj) -> bytes:
    """PNG bytes of a matplotlib Figure, a pyvista.Plotter, or PNG bytes (passed through)."""
    if isinstance(obj, (bytes, bytearray)):
        return bytes(obj)
    if hasattr(obj, "savefig"):
        return figure_png(obj)
    if hasattr(obj, "screenshot"):
        return plotter_png(obj)
    raise TypeError(f"to_png: expected a matplotlib Figure, a pyvista Plotter or PNG bytes, got {type(obj).__name__}")


def save_png(obj, path) -> str:
    """Write a Figure or a Plotter to `path` as PNG (atomically). Returns the path."""
    from fine2coarse.files import atomic_write_bytes

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(path, to_png(obj))
    return str(path)
