"""A live picture of a training run: the loss terms and the cuboid count against Γ(φ), epoch by epoch."""

from __future__ import annotations

from typing import Callable

from fine2coarse.vis.images import figure_png, new_figure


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
