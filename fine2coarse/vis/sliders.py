"""Sliders: ipywidgets controls and `SliderPanel`, which redraws ``render(**values)`` whenever a control changes.

The result (figures and plotters as PNG images, strings as HTML) shows in one output area; `schedule_explorer`
(`fine2coarse.vis.target_functions`) is built on it and notebooks reuse it (e.g. a θ_merge slider). Slider panels
always show PNG snapshots, which work with every PyVista backend. ipywidgets is imported inside the functions.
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
