"""Sliders: ipywidgets controls, `SliderPanel` (redraws ``render(**values)`` as pictures) and `LiveScene` (one 3D
view whose actors follow the controls).

`SliderPanel` shows its result (figures and plotters as PNG images, strings as HTML) in one output area;
`schedule_explorer` (`fine2coarse.vis.target_functions`) is built on it. Its pictures are PNG snapshots, which work
with every PyVista backend.

`LiveScene` keeps one PyVista plotter and calls ``draw(plotter, **values)`` on every change. Under a live backend
(PyVista's trame, as `make lab` sets) the plotter is one live view: the learner turns and zooms it with the mouse
while moving the sliders, and every change replaces the actors inside that view, keeping the learner's camera.
Under any other backend (static, the headless tests) every change shows a PNG snapshot of the same plotter.

    >>> scene = LiveScene({"theta": float_slider("θ_merge", 0.8, 1.6, 1.2)}, draw, shape=(1, 2))
    >>> scene              # in a notebook: the sliders and the (live) view
    >>> scene.set(theta=1.0)   # what a slider move does, from code

ipywidgets and pyvista are imported inside the functions.
"""

from __future__ import annotations

from typing import Any, Callable, Mapping, Sequence

from fine2coarse.vis.images import to_png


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


class _Controlled:
    """What SliderPanel and LiveScene share: named controls (self.controls) whose changes call self.redraw()."""

    controls: dict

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


class SliderPanel(_Controlled):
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


LIVE_BACKENDS = ("trame", "server", "client")


def live_backend() -> str | None:
    """PyVista's Jupyter backend when it shows live views ("trame", "server", "client"), else None (e.g. "static")."""
    import pyvista as pv

    backend = pv.global_theme.jupyter_backend
    return backend if backend in LIVE_BACKENDS else None


class LiveScene(_Controlled):
    """Controls + one PyVista plotter whose actors ``draw(plotter, **values)`` replaces after every change.

    controls: name -> ipywidgets control; `draw` gets the plotter (with `shape` subplots, every actor of the last
    draw removed) and each control's value as the keyword `name`. It adds the scene's meshes (e.g. with
    `cuboid_plotter(..., plotter=plotter)`) and may return a str, HTML shown below the view (numbers of the scene).
    live: None follows the backend (`live_backend`); False always shows PNG snapshots (e.g. for a check that should
    not open a second live view). The first draw sets the camera; later draws keep the camera where it is, so a
    view the learner turned stays turned. The last snapshot (PNG bytes, static mode only) is in `.pngs`, the last
    HTML in `.text`; `snapshot()` renders the plotter to PNG bytes in either mode.
    """

    def __init__(self, controls: Mapping[str, Any], draw: Callable[..., Any], shape=(1, 1),
                 window_size=(640, 480), title: str | None = None, live: bool | None = None):
        import ipywidgets as w

        from fine2coarse.vis.scene import new_plotter

        self.controls = dict(controls)
        self.draw = draw
        self.backend = live_backend() if live in (None, True) else None
        self.live = self.backend is not None
        if self.live:
            import pyvista as pv

            pv.set_jupyter_backend(self.backend)  # starts the kernel's trame server (once)
            self.plotter = pv.Plotter(shape=tuple(shape), window_size=list(window_size), notebook=True)
        else:
            self.plotter = new_plotter(shape, window_size, off_screen=True)
        self.pngs: list[bytes] = []
        self.text: str | None = None
        self.error: str | None = None
        self.redraws = 0
        self.image = w.Image(format="png")
        self.html = w.HTML()
        # The box carries the CSS class "widget-output", as SliderPanel's does: front ends and the browser test
        # find the picture (an image, or the live view's iframe) there.
        self.view = w.VBox([])
        self.view.add_class("widget-output")
        self.redraw()
        if self.live:
            self.viewer = self.plotter.show(jupyter_backend=self.backend, return_viewer=True)
            self.view.children = [self.viewer]
        else:
            self.viewer = None
            self.view.children = [self.image]
        children = [w.HTML(f"<b>{title}</b>")] if title else []
        self.ui = w.VBox(children + [w.VBox(list(self.controls.values())), self.view, self.html])
        for control in self.controls.values():
            control.observe(self._changed, names="value")

    def redraw(self) -> None:
        """Remove the actors, draw the scene for the current values, keep the camera, show the result."""
        pl = self.plotter
        cameras = [r.camera_position for r in pl.renderers] if self.redraws else None
        # DECISION: a live view renders nothing while the actors are replaced. Every add_mesh renders, and the
        # view's render callback pushes each of those frames to the browser (seconds for a scene of a few dozen
        # actors, and the learner would watch it half drawn); the callbacks are set aside and the view gets one
        # update at the end. Off screen (PNGs) the renders stay: the snapshot is taken from them.
        callbacks = getattr(pl, "_on_render_callbacks", None) if self.live else None
        if callbacks is not None:
            pl._on_render_callbacks = set()
        pl.suppress_rendering = self.live
        try:
            pl.clear_actors()
            text = self.draw(pl, **self.values())
            self.error = None
        except ValueError as e:  # a value the scene cannot draw: say so instead of a traceback
            text, self.error = f"<p style='color:#b00'>{e}</p>", str(e)
        finally:
            pl.suppress_rendering = False
            if callbacks is not None:
                pl._on_render_callbacks = callbacks
        if cameras is not None:
            for renderer, camera in zip(pl.renderers, cameras):
                renderer.camera_position = camera
        self.text = text if isinstance(text, str) else None
        self.html.value = self.text or ""
        self.redraws += 1
        if self.live:
            if pl.render_window is not None:
                pl.render_window.Render()  # the one render of the new actors (no callbacks: one frame to send)
            if getattr(self, "viewer", None) is not None:
                self.viewer.viewer.update()  # sends that frame to the browser
        else:
            self.pngs = [self.snapshot()]
            self.image.value = self.pngs[0]

    def snapshot(self) -> bytes:
        """The plotter as PNG bytes (off screen; the view stays as it is)."""
        return to_png(self.plotter)

    def _ipython_display_(self) -> None:
        from IPython.display import display

        display(self.ui)


def live_scene(draw: Callable[..., Any], controls: Mapping[str, Any] | None = None, title: str | None = None,
               shape=(1, 1), window_size=(640, 480), live: bool | None = None, **more_controls) -> LiveScene:
    """`LiveScene` from a draw function and controls given as a dict and/or keywords."""
    return LiveScene({**(controls or {}), **more_controls}, draw, shape=shape, window_size=window_size, title=title,
                     live=live)
