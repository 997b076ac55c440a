"""Pictures of the target functions Γ(φ): the curves, a table of the counts, and the slider explorer.

    >>> from fine2coarse import vis
    >>> fig = vis.plot_schedules(128, 7, 1000)              # the four target functions Γ(φ) (schedules.target_count)
    >>> vis.schedule_explorer()                              # sliders κ_max, κ_min, kind, epochs
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from fine2coarse.schedules import KINDS, target_at
from fine2coarse.vis.images import new_figure
from fine2coarse.vis.sliders import SliderPanel, dropdown, float_slider, int_slider

# The four target functions of the paper's ablation; `constant` (the fixed-count baseline) is extra.
PAPER_KINDS = ("linear", "exp", "cosine", "half-cos")
KIND_COLORS = {"linear": "#1f77b4", "exp": "#ff7f0e", "cosine": "#2ca02c", "half-cos": "#d62728", "constant": "#7f7f7f"}


def schedule_curves(kappa_max: int, kappa_min: int, epochs: int, kind="half-cos", span: float = 1.0):
    """Gamma and its integer count at every epoch 0..epochs.

    -> (epoch (E+1,) int, Gamma (E+1,) float, count (E+1,) int), phi = epoch / epochs. span < 1: Gamma falls over
    the first `span` of training and then holds kappa_min (schedules.schedule_progress, the cpu preset's 0.5).
    """
    if epochs < 1:
        raise ValueError(f"epochs must be >= 1, got {epochs}")
    epoch = np.arange(epochs + 1)
    targets = [target_at(e / epochs, kind, kappa_max, kappa_min, span) for e in epoch]  # what training reads
    return (epoch, np.array([t.gamma for t in targets], dtype=np.float64),
            np.array([t.count for t in targets], dtype=np.int64))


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
        f"<tr><td>{i}</td><td>{i / epochs:.2f}</td><td>{gamma[i]:.2f}</td><td><b>{count[i]}</b></td></tr>"
        for i in picks
    )
    mean = count.mean()
    return (
        "<table class='f2c-counts'><tr><th>epoch</th><th>phi</th><th>Gamma</th><th>count</th></tr>"
        f"{cells}</table><p>mean count over training: {mean:.1f} cuboids "
        f"({100 * mean / kappa_max:.0f}% of kappa_max)</p>"
    )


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
