"""Pictures and sliders for the course: plot helpers that return objects.

Every helper builds and returns an object (a matplotlib ``Figure``, a ``pyvista.Plotter``, an
ipywidgets panel); notebooks show it, tests inspect it. matplotlib, pyvista and ipywidgets are
imported inside the functions, so ``import fine2coarse`` works without them.

    >>> from fine2coarse import viz
    >>> fig = viz.plot_schedules(128, 7, 1000)              # the four target functions Gamma(phi)
    >>> viz.schedule_explorer()                              # sliders kappa_max, kappa_min, kind, epochs
    >>> viz.cuboid_plotter(cuboid_set, points=xyz).show()    # cuboids coloured by global index
    >>> png = viz.plotter_png(viz.cuboid_plotter(cuboid_set))  # the same, rendered off screen to PNG bytes

The generic slider helper `slider_panel(render, controls)` redraws ``render(**values)`` whenever a
control changes and shows the result (figures and plotters as PNG images, strings as HTML) in one
output area; `schedule_explorer` is built on it and other notebooks reuse it (e.g. a theta_merge slider).

3D views: ``Plotter.show()`` uses whatever PyVista backend the environment selects (trame in an
interactive JupyterLab with ``pyvista[jupyter]``, ``static`` PNGs when ``PYVISTA_JUPYTER_BACKEND=static``
as in the tests). Slider panels always show PNG snapshots, which work with every backend.
"""

from __future__ import annotations

import io
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from fine2coarse.schedules import KINDS, integer_count, schedule_progress, target_count

# The four target functions of the paper's ablation; `constant` (the fixed-count baseline) is extra.
PAPER_KINDS = ("linear", "exp", "cosine", "half-cos")
KIND_COLORS = {"linear": "#1f77b4", "exp": "#ff7f0e", "cosine": "#2ca02c", "half-cos": "#d62728", "constant": "#7f7f7f"}


# -------------------------------------------------------------------------------------------------
# Figures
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


# -------------------------------------------------------------------------------------------------
# Target functions Gamma(phi)
def schedule_curves(kappa_max: int, kappa_min: int, epochs: int, kind="half-cos", span: float = 1.0):
    """Gamma and its integer count at every epoch 0..epochs.

    -> (epoch (E+1,) int, Gamma (E+1,) float, count (E+1,) int), phi = epoch / epochs. span < 1: Gamma falls over
    the first `span` of training and then holds kappa_min (schedules.schedule_progress, the cpu preset's 0.5).
    """
    if epochs < 1:
        raise ValueError(f"epochs must be >= 1, got {epochs}")
    epoch = np.arange(epochs + 1)
    phi = np.array([schedule_progress(e / epochs, span) for e in epoch])
    gamma = np.asarray(target_count(phi, kind, kappa_max, kappa_min), dtype=np.float64)
    return epoch, gamma, integer_count(gamma, kappa_min, kappa_max)


def plot_schedules(
    kappa_max: int = 128,
    kappa_min: int = 7,
    epochs: int = 1000,
    kinds: Sequence = PAPER_KINDS,
    integer: bool = True,
    highlight: str | None = None,
    epoch: int | None = None,
    figsize: tuple[float, float] = (6.4, 4.0),
    span: float = 1.0,
):
    """Gamma(phi) of each kind over the epochs, as a matplotlib Figure (see `new_figure`).

    integer: also draw the integer cuboid count per epoch (thin step line) that the abstraction loss uses.
    highlight: draw this kind bold and the others faded. epoch: mark this epoch with a vertical line.
    A kind can be a callable f(phi, kappa_max, kappa_min) (its label is the function's name).
    """
    fig = new_figure(figsize)
    ax = fig.add_subplot()
    for kind in kinds:
        name = kind if isinstance(kind, str) else getattr(kind, "__name__", "custom")
        e, gamma, count = schedule_curves(kappa_max, kappa_min, epochs, kind, span)
        color = KIND_COLORS.get(name)
        faded = highlight is not None and name != highlight
        alpha, width = (0.3, 1.2) if faded else (1.0, 2.2 if highlight == name else 1.8)
        (line,) = ax.plot(e, gamma, color=color, lw=width, alpha=alpha, label=f"{name}")
        line.set_gid(f"gamma:{name}")
        if integer:
            (step,) = ax.plot(e, count, color=line.get_color(), lw=0.8, alpha=alpha, drawstyle="steps-post")
            step.set_gid(f"count:{name}")
    if epoch is not None:
        ax.axvline(epoch, color="k", lw=0.8, ls="--")
    if span < 1.0:
        ax.axvline(span * epochs, color="0.5", lw=0.8, ls="-.", label=f"span {span:g}: Γ = κ_min from here")
    ax.axhline(kappa_min, color="0.5", lw=0.6, ls=":")
    ax.set_xlim(0, epochs)
    ax.set_ylim(0, kappa_max * 1.05)
    ax.set_xlabel(f"epoch  (φ = epoch / {epochs})")
    ax.set_ylabel("Γ(φ): target number of cuboids")
    ax.set_title(f"target functions, κ_max = {kappa_max}, κ_min = {kappa_min}")
    ax.legend(title="thin steps: integer count" if integer else None, fontsize=8, title_fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def count_table_html(kappa_max: int, kappa_min: int, epochs: int, kind="half-cos", rows: int = 11,
                     span: float = 1.0) -> str:
    """An HTML table of epoch, phi, Gamma and the integer count at `rows` evenly spaced epochs."""
    e, gamma, count = schedule_curves(kappa_max, kappa_min, epochs, kind, span)
    picks = np.unique(np.linspace(0, epochs, rows).round().astype(int))
    cells = "".join(
        f"<tr><td>{i}</td><td>{i / epochs:.2f}</td><td>{gamma[i]:.2f}</td><td><b>{count[i]}</b></td></tr>" for i in picks
    )
    mean = count.mean()
    return (
        "<table class='f2c-counts'><tr><th>epoch</th><th>phi</th><th>Gamma</th><th>count</th></tr>"
        f"{cells}</table><p>mean count over training: {mean:.1f} cuboids "
        f"({100 * mean / kappa_max:.0f}% of kappa_max)</p>"
    )


# -------------------------------------------------------------------------------------------------
# Images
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


def save_png(obj, path) -> str:
    """Write a Figure or a Plotter to `path` as PNG (atomically). Returns the path."""
    from pathlib import Path

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = to_png(obj)
    from fine2coarse.files import atomic_write_bytes

    atomic_write_bytes(path, data)
    return str(path)


def to_png(obj) -> bytes:
    """PNG bytes of a matplotlib Figure, a pyvista.Plotter, or PNG bytes (passed through)."""
    if isinstance(obj, (bytes, bytearray)):
        return bytes(obj)
    if hasattr(obj, "savefig"):
        return figure_png(obj)
    if hasattr(obj, "screenshot"):
        return plotter_png(obj)
    raise TypeError(f"to_png: expected a matplotlib Figure, a pyvista Plotter or PNG bytes, got {type(obj).__name__}")


# -------------------------------------------------------------------------------------------------
# Cuboids in 3D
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
    point_color: str = "black",
    point_size: float = 4.0,
    point_scalars=None,
    labels: bool = False,
    window_size: tuple[int, int] = (640, 480),
    off_screen: bool | None = None,
    title: str | None = None,
):
    """A pyvista.Plotter showing cuboids coloured by their global index (geometry.index_colors).

    cuboids: a CuboidSet or (rotation, translation, half_size[, index]) arrays or tensors, (M, .) or (1, M, .).
    points: optional (N, 3) points (or (1, N, 3)), e.g. the input surface point cloud, drawn as dots;
    point_scalars (N,) colours them with a colour map instead. labels: write each cuboid's index at its centre.
    The same index always gets the same colour, so cuboids of different shapes that come from the same
    latent l_c^m look alike. Returns the plotter; call ``.show()`` (notebooks) or `plotter_png` (files).
    """
    import pyvista as pv

    from fine2coarse.geometry import to_pyvista

    r, t, s, idx = _cuboid_arrays(cuboids, index)
    if plotter is None:
        plotter = pv.Plotter(window_size=list(window_size), off_screen=pv.OFF_SCREEN if off_screen is None else off_screen)
    if len(r):
        mesh = to_pyvista(r, t, s, idx)
        plotter.add_mesh(mesh, scalars="rgba", rgb=True, opacity=opacity)
        if show_edges:  # the 12 box edges of each cuboid (not the triangle diagonals)
            edges = mesh.extract_feature_edges(feature_angle=30, boundary_edges=False, non_manifold_edges=False,
                                               manifold_edges=False)
            plotter.add_mesh(edges, color="#333333", line_width=1.5)
        if labels:
            plotter.add_point_labels(t, [str(i) for i in idx], font_size=12, shape_opacity=0.4, always_visible=True)
    if points is not None:
        p = points.detach().cpu().numpy() if hasattr(points, "detach") else np.asarray(points)
        p = p.reshape(-1, 3)
        cloud = pv.PolyData(p.astype(np.float64))
        if point_scalars is not None:
            cloud.point_data["value"] = np.asarray(point_scalars).reshape(-1)
            plotter.add_mesh(cloud, scalars="value", point_size=point_size, render_points_as_spheres=True)
        else:
            plotter.add_mesh(cloud, color=point_color, point_size=point_size, render_points_as_spheres=True)
    if title:
        plotter.add_text(vtk_text(title), font_size=10)
    y_up(plotter)
    return plotter


# The one camera of the course's 3D pictures: from the front-right-top, +y up (the up axis of every prepared shape;
# PyVista's "iso" view is z-up and shows y-up shapes lying on their back).
Y_UP_CAMERA = [(1.3, 1.0, 1.8), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0)]


def y_up(plotter, camera=Y_UP_CAMERA):
    """Point the plotter's (current subplot's) camera from the front-right-top with +y up, and fit the scene."""
    plotter.camera_position = [tuple(c) for c in camera]
    plotter.reset_camera()
    return plotter


# VTK's text renderer draws Latin-1 only: Greek letters and subscripts vanish from a title ("Γ = 8" becomes " = 8").
_VTK_NAMES = {"Γ": "Gamma", "γ": "gamma", "κ": "kappa", "θ": "theta", "φ": "phi", "ε": "eps", "λ": "lambda",
              "α": "alpha", "β": "beta", "Δ": "Delta", "→": "->", "≈": "~", "≤": "<=", "≥": ">=", "·": "*"}


def vtk_text(text: str) -> str:
    """`text` with the symbols VTK cannot draw spelled out (Γ -> Gamma, θ -> theta, ...)."""
    for symbol, name in _VTK_NAMES.items():
        text = text.replace(symbol, name)
    return text


def add_points(plotter, xyz, color=None, scalars=None, rgb: bool = False, size: float = 5.0, cmap=None, clim=None,
               name: str = "value"):
    """Points (N, 3) as spheres: one colour, or coloured by `scalars` (N,) through `cmap`, or RGB (N, 3) uint8."""
    import pyvista as pv

    cloud = pv.PolyData(np.asarray(xyz, dtype=np.float64).reshape(-1, 3))
    kw = dict(point_size=size, render_points_as_spheres=True, show_scalar_bar=False)
    if scalars is None:
        plotter.add_mesh(cloud, color=color or "black", **kw)
    else:
        cloud.point_data[name] = np.asarray(scalars)
        plotter.add_mesh(cloud, scalars=name, rgb=rgb, cmap=cmap, clim=clim, **kw)
    return plotter


def axis_angle(axis, degrees: float) -> np.ndarray:
    """Unit quaternion (w, x, y, z) (4,) of a rotation by `degrees` about `axis` (3,)."""
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    half = np.radians(degrees) / 2
    return np.r_[np.cos(half), np.sin(half) * axis]


def box_set(centres, halves, quats=None, existence=None, index=None):
    """A CuboidSet from centres (M, 3), half sizes (M, 3) and optional quaternions (M, 4) (default: identity),
    existence (M,) (default 1) and global indices (M,) (default 0..M-1): hand-made cuboids for the lessons."""
    from fine2coarse.cuboids import CuboidSet

    centres = np.asarray(centres, dtype=float).reshape(-1, 3)
    M = len(centres)
    q = np.tile([1.0, 0, 0, 0], (M, 1)) if quats is None else np.asarray(quats, dtype=float).reshape(M, 4)
    g = np.ones(M) if existence is None else np.asarray(existence, dtype=float)
    idx = np.arange(M) if index is None else np.asarray(index)
    return CuboidSet(q, centres, np.asarray(halves, dtype=float).reshape(M, 3), g, idx)


# -------------------------------------------------------------------------------------------------
# Sliders
def int_slider(description: str, min: int, max: int, value: int, step: int = 1):
    """An ipywidgets IntSlider with a readable description width."""
    import ipywidgets as w

    return w.IntSlider(value=value, min=min, max=max, step=step, description=description,
                       continuous_update=False, style={"description_width": "initial"})


def float_slider(description: str, min: float, max: float, value: float, step: float = 0.01):
    """An ipywidgets FloatSlider with a readable description width."""
    import ipywidgets as w

    return w.FloatSlider(value=value, min=min, max=max, step=step, description=description,
                         continuous_update=False, style={"description_width": "initial"}, readout_format=".2f")


def dropdown(description: str, options: Sequence, value=None):
    """An ipywidgets Dropdown."""
    import ipywidgets as w

    return w.Dropdown(options=list(options), value=value if value is not None else list(options)[0],
                      description=description, style={"description_width": "initial"})


class SliderPanel:
    """Controls + one output area that shows ``render(**values)`` again after every change.

    controls: name -> ipywidgets control; `render` gets each control's value as the keyword `name`.
    render returns what to show: a matplotlib Figure or a pyvista.Plotter (shown as a PNG image; a
    plotter is closed after its snapshot, so render builds a new one each time),
    a str (HTML), any other displayable object, or a tuple/list of those. The last result's images
    are kept in `.pngs` (PNG bytes, one per figure/plotter) so tests and scripts can compare them.

        >>> panel = SliderPanel({"theta": float_slider("θ_merge", 0.5, 2.0, 1.2)}, lambda theta: make_plot(theta))
        >>> panel            # in a notebook: shows the sliders and the picture
        >>> panel.set(theta=1.4)   # what a slider move does, from code
    """

    def __init__(self, controls: Mapping[str, Any], render: Callable[..., Any], title: str | None = None,
                 layout: str = "vertical"):
        import ipywidgets as w

        self.controls = dict(controls)
        self.render = render
        # DECISION: the result is shown by Image and HTML widgets whose values are replaced on every redraw, not
        # by an Output widget that captures display() calls: no capture state to keep in sync with the front end
        # (headless runs through nbclient stalled for minutes after some captured redraws), and a redraw is one
        # value change per image. The box carries the CSS class "widget-output" so front ends and the browser
        # test find the pictures where an Output widget would have them. Other displayable results still go
        # to an Output widget.
        self.view = w.VBox([])
        self.view.add_class("widget-output")
        self.output = self.view  # the area that shows the result (kept under its former name)
        self.result: Any = None
        self.pngs: list[bytes] = []
        self.error: str | None = None
        self.redraws = 0
        box = w.HBox if layout == "horizontal" else w.VBox
        children = [w.HTML(f"<b>{title}</b>")] if title else []
        children += [box(list(self.controls.values())), self.view]
        self.ui = w.VBox(children)
        for control in self.controls.values():
            control.observe(self._changed, names="value")
        self.redraw()

    def values(self) -> dict[str, Any]:
        return {name: c.value for name, c in self.controls.items()}

    def set(self, **values) -> None:
        """Set controls by name (each change redraws, as a slider move would)."""
        for name, v in values.items():
            if name not in self.controls:
                raise KeyError(f"no control {name!r}; controls are {list(self.controls)}")
            self.controls[name].value = v

    def _changed(self, change) -> None:
        self.redraw()

    def redraw(self) -> None:
        import ipywidgets as w
        from IPython.display import display

        try:
            result = self.render(**self.values())
            self.error = None
        except ValueError as e:  # e.g. kappa_min > kappa_max: say so instead of a traceback
            result, self.error = f"<p style='color:#b00'>{e}</p>", str(e)
        items = list(result) if isinstance(result, (tuple, list)) else [result]
        pngs, shown = [], []
        for item in items:
            if hasattr(item, "savefig") or hasattr(item, "screenshot"):
                png = to_png(item)
                if hasattr(item, "close") and hasattr(item, "screenshot"):
                    item.close()
                pngs.append(png)
                shown.append(("image", png))
            elif isinstance(item, str):
                shown.append(("html", item))
            elif item is not None:
                shown.append(("other", item))
        old = list(self.view.children)
        kinds = [k for k, _ in shown]
        reuse = len(old) == len(shown) and all(getattr(c, "_f2c_kind", None) == k for c, k in zip(old, kinds))
        children = []
        for i, (kind, value) in enumerate(shown):
            if reuse and kind != "other":
                child = old[i]
            elif kind == "image":
                child = w.Image(format="png")
            elif kind == "html":
                child = w.HTML()
            else:
                child = w.Output()
            child._f2c_kind = kind
            if kind == "image":
                child.value = value
            elif kind == "html":
                child.value = value
            else:
                with child:
                    display(value)
            children.append(child)
        self.result, self.pngs = result, pngs
        self.redraws += 1
        if not reuse:
            self.view.children = children

    def _ipython_display_(self) -> None:
        from IPython.display import display

        display(self.ui)


def slider_panel(render: Callable[..., Any], controls: Mapping[str, Any] | None = None, title: str | None = None,
                 **more_controls) -> SliderPanel:
    """`SliderPanel` from a render function and controls given as a dict and/or keywords."""
    return SliderPanel({**(controls or {}), **more_controls}, render, title=title)


class ScheduleExplorer(SliderPanel):
    """Sliders κ_max, κ_min, kind, epochs, an epoch marker and the schedule span over the target functions Γ(φ).

    Redraws the four curves with the chosen kind highlighted, the integer count per epoch as steps, and
    a table of the counts. κ_min's slider never goes above κ_max; the epoch marker never past epochs.
    """

    def __init__(self, kappa_max: int = 128, kappa_min: int = 7, kind: str = "half-cos", epochs: int = 1000,
                 epoch: int = 0, kinds: Sequence[str] = PAPER_KINDS, max_kappa: int = 256, max_epochs: int = 2000,
                 span: float = 1.0):
        self.kinds = tuple(kinds)
        controls = {
            "kappa_max": int_slider("κ_max", 1, max_kappa, kappa_max),
            "kappa_min": int_slider("κ_min", 1, kappa_max, kappa_min),
            "kind": dropdown("kind", [k for k in KINDS if k in self.kinds or k == kind], kind),
            "epochs": int_slider("epochs", 1, max_epochs, epochs),
            "epoch": int_slider("epoch", 0, epochs, epoch),
            "span": float_slider("schedule span", 0.1, 1.0, span, step=0.05),
        }
        super().__init__(controls, self._render, title="Target function Γ(φ)")

    def _changed(self, change) -> None:
        c = self.controls
        # Keep the dependent limits consistent before redrawing (one redraw per user action).
        if change["owner"] is c["kappa_max"]:
            c["kappa_min"].max = c["kappa_max"].value
        if change["owner"] is c["epochs"]:
            c["epoch"].max = c["epochs"].value
        self.redraw()

    def _render(self, kappa_max, kappa_min, kind, epochs, epoch, span=1.0):
        epoch = min(epoch, epochs)
        fig = plot_schedules(kappa_max, kappa_min, epochs, kinds=self.kinds, highlight=kind, epoch=epoch, span=span)
        _, gamma, count = schedule_curves(kappa_max, kappa_min, epochs, kind, span)
        now = (f"<p><b>{kind}</b> at epoch {epoch} (φ = {epoch / epochs:.3f}, span {span:g}): Γ = {gamma[epoch]:.2f} → "
               f"<b>{count[epoch]}</b> cuboids</p>")
        return fig, now + count_table_html(kappa_max, kappa_min, epochs, kind, span=span)


def schedule_explorer(kappa_max: int = 128, kappa_min: int = 7, kind: str = "half-cos", epochs: int = 1000,
                      **kwargs) -> ScheduleExplorer:
    """The interactive Γ(φ) explorer (display it as a notebook cell's last expression)."""
    return ScheduleExplorer(kappa_max=kappa_max, kappa_min=kappa_min, kind=kind, epochs=epochs, **kwargs)


# -------------------------------------------------------------------------------------------------
# Live training
class TrainingMonitor:
    """A live figure for `train(..., on_epoch_end=monitor)`: the loss terms and the cuboid count against Γ(φ),
    redrawn every `every` epochs while the run trains (in a notebook: one image updated in place; call `show()`
    after the run for the final state).

    Keeps the log records it received (`.records`) and the number of redraws (`.redraws`); `figure()` draws the
    current state. Call it as on_epoch_end(epoch, model, record); `also` is called first (e.g. a SnapshotRecorder).
    """

    def __init__(self, every: int = 1, also: Callable | None = None, title: str = "training, live"):
        self.every, self.also, self.title = max(1, int(every)), also, title
        self.records: list[dict] = []
        self.redraws = 0
        self._handle = None

    def figure(self):
        fig = new_figure((9.0, 3.2))
        ax1, ax2 = fig.subplots(1, 2)
        e = [r["epoch"] for r in self.records]
        for key in ("loss", "L_surf", "L_vol", "L_abs"):
            ax1.plot(e, [max(r[key], 1e-12) for r in self.records], label=key)
        ax1.set_yscale("log")
        ax1.set_xlabel("epoch")
        ax1.legend(fontsize=7)
        ax1.set_title(f"{self.title}: loss terms")
        ax2.plot(e, [r["target_count"] for r in self.records], "k", drawstyle="steps-post", label="Γ(φ) (integer)")
        ax2.plot(e, [r["mean_cuboids"] for r in self.records], label="mean cuboids with γ > 0.5")
        ax2.plot(e, [r["active_latents"] for r in self.records], ls=":", label="active latents")
        ax2.set_xlabel("epoch")
        ax2.legend(fontsize=7)
        ax2.set_title("cuboid count against Γ(φ)")
        return fig

    def __call__(self, epoch: int, model, record: dict) -> None:
        if self.also is not None:
            self.also(epoch, model, record)
        self.records.append(dict(record))
        if len(self.records) % self.every == 0:
            self.show()

    def show(self) -> None:
        from IPython.display import Image, display

        img = Image(data=figure_png(self.figure()), format="png")
        if self._handle is None:
            self._handle = display(img, display_id=True)
        else:
            self._handle.update(img)
        self.redraws += 1
