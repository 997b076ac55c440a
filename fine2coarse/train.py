"""Training the fine-to-coarse network (paper, "Hyper-Parameters", "Abstraction loss").

    budget (plan_budget): `epochs`, or with `steps` > 0 round(steps / steps_per_epoch) epochs, so that a
    collection of any size trains for about `steps` optimisation steps (printed, with the estimated minutes
    and the torch threads (fine2coarse.threads), and written to RUN/budget.json before the first step)
    for epoch e = 0 .. epochs-1:                                                     (train: the loop)
        phi = e / epochs;  count = integer Gamma(min(phi / schedule_span, 1))    (schedules.target_at; span 1: paper)
        run_epoch, every batch (train_step):
                     augment (data.augment: scale, mirror x, rotation about y; off unless configured),
                     L = lambda_vol L_vol + lambda_surf L_surf + lambda_abs L_abs(count)   (losses.total_loss)
                     AdamW step, learning rate: linear warm-up, then cosine annealing (per step)
        prune:       mask the active latents whose gamma < prune_threshold on every training shape
                     of the epoch (never below kappa_min)
        then write RUN/checkpoint.pt (checkpoints.save_training_checkpoint) and a line of RUN/log.jsonl

Fine-tuning (init): the run starts from a checkpoint's weights and pruning mask; when Γ is held at κ_min
(schedule=constant) and κ_min is below the one the checkpoint was trained to, reduce_latents first drops the latents
L_rec misses least (one at a time), and the dropped indices go into the checkpoint's meta ("dropped_latents").
Keep-best (init and `holdout`; `train --init` holds out 20 %): a seeded share of the training shapes is not trained
on; the start and the network every `check_every` steps (and at the end) are scored on it (hold-out IoU, HoldOut),
and the best of them, the start included, is what RUN/checkpoint.pt holds when the run ends (the last step's weights
then go to RUN/last.pt); RUN/holdout.json, the log and the checkpoint's meta ("holdout") say what was kept and why.

Batching and reproducibility: the epoch's batches are a seeded permutation of the training shapes (_epoch_batches,
read through data.dataset.make_loader), and every random draw comes from generators seeded by (seed, epoch, shape
index): the shuffle, each shape's FPS start and cuboid samples. So workers compute the same items, `resume`
continues with the same weights as an uninterrupted run, and DistributedDataParallel matches one process.
Files in RUN: config.yaml; budget.json (epochs, steps, estimated seconds per step, threads); log.jsonl (one object
per epoch: steps_done, phi, target_count, active_latents, mean_cuboids, every loss term, lr, seconds); with
keep-best holdout.json, best.pt while training and last.pt; checkpoint.pt, written atomically every epoch (model
with its pruning mask `active`, optimizer, scheduler, config, RNG states, epoch, meta), only tensors, numbers,
strings, lists and dicts, so it loads with torch.load(weights_only=True) (fine2coarse.checkpoints);
.fine2coarse.lock while training (fine2coarse.files.FolderLock). A torn last line of log.jsonl (a killed run) is
skipped by read_log and dropped when the run resumes. `fine2coarse train` refuses a RUN that already holds a run
unless --resume or --overwrite is given (check_run_folder); the library's train() replaces it, as the notebooks do.

Several GPUs or nodes: `torchrun --nproc_per_node=G -m fine2coarse train ...`: each process takes its share of every
batch (batch_size is global), DDP averages the gradients (nccl on CUDA, gloo on CPU or with F2C_DIST_BACKEND=gloo),
pruning uses the maximum gamma over all processes, and rank 0 writes the files.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
import weakref
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, NamedTuple

import numpy as np
import torch
import torch.distributed as dist

from fine2coarse.checkpoints import (
    load_weights,
    network_schedule,
    read_checkpoint,
    read_training_checkpoint,
    resolve_device,
    restore_training_state,
    save_training_checkpoint,
)
from fine2coarse.config import Config, assigned_keys
from fine2coarse.data.augment import Augmentation, augment_batch
from fine2coarse.data.dataset import make_loader
from fine2coarse.files import FolderLock, read_jsonl, write_jsonl
from fine2coarse.losses import reconstruction_loss, total_loss
from fine2coarse.model import Fine2CoarseNet
from fine2coarse.schedules import Target, target_at
from fine2coarse.threads import choose_threads, wait_policy_note

LOSS_TERMS = ("loss", "L_surf", "L_vol", "L_abs", "surf_p_to_x", "surf_x_to_p", "vol_p_to_x", "vol_x_to_p")


class TrainingDiverged(RuntimeError):
    """The loss became NaN or infinite; the last good checkpoint is kept."""


# -------------------------------------------------------------------------------------------------
def mix_seed(*parts: int) -> int:
    """A 63-bit seed from integers (seed, epoch, shape index, ...), stable across runs and processes."""
    h = 0x243F6A8885A308D3
    for p in parts:
        h = (h ^ (int(p) + 0x9E3779B97F4A7C15 + (h << 6) + (h >> 2))) & 0xFFFFFFFFFFFFFFFF
    return h & 0x7FFFFFFFFFFFFFFF


def seeded_starts(num_points: int, keys: list[tuple[int, ...]], device) -> tuple[list[torch.Generator], torch.Tensor]:
    """One generator per shape, seeded by mix_seed(*key), and the point each shape's FPS starts from, drawn from it.
    The generators go on to draw the shape's cuboid samples (losses.total_loss), so a shape's step is the same
    alone or in any batch. -> (B generators, (B,) start indices in [0, num_points))."""
    gens = [torch.Generator(device).manual_seed(mix_seed(*key)) for key in keys]
    start = torch.stack([torch.randint(num_points, (1,), generator=g, device=device) for g in gens]).view(-1)
    return gens, start


def lr_factor(step: int, warmup_steps: int, total_steps: int) -> float:
    """Linear warm-up to 1 over warmup_steps, then cosine annealing to 0 at total_steps."""
    if step < warmup_steps:
        return (step + 1) / warmup_steps
    span = max(1, total_steps - warmup_steps)
    return 0.5 * (1.0 + math.cos(math.pi * min(1.0, (step - warmup_steps) / span)))


class Budget(NamedTuple):
    """What a run costs: epochs of steps_per_epoch optimisation steps (total_steps), warm-up steps."""

    epochs: int
    steps_per_epoch: int
    total_steps: int
    warmup_steps: int
    num_shapes: int


def plan_budget(cfg: Config, num_shapes: int, world: int = 1) -> Budget:
    """The run's epochs and steps for `num_shapes` training shapes (cfg.steps > 0: a step budget).

    Step budget: epochs = max(1, round(steps / steps_per_epoch)), so the run takes about `steps` steps
    whatever the collection's size; warm-up = min(warmup_steps, total_steps). Epoch budget (steps = 0):
    cfg.epochs epochs, warm-up cfg.warmup_epochs epochs (the paper).
    """
    spe = len(_epoch_batches(num_shapes, cfg.batch_size, world, cfg.seed, 0))
    if spe == 0:
        raise ValueError(f"train: {num_shapes} training shapes make no batch for {world} processes")
    if cfg.steps > 0:
        epochs = max(1, round(cfg.steps / spe))
        return Budget(epochs, spe, epochs * spe, min(cfg.warmup_steps, epochs * spe), num_shapes)
    return Budget(cfg.epochs, spe, cfg.epochs * spe, cfg.warmup_epochs * spe, num_shapes)


def estimate_step_seconds(model, dataset, cfg: Config, dev: torch.device, repeats: int = 2) -> float:
    """Seconds of one training step (forward, loss, backward) measured on the first batch; leaves no trace:
    random state forked, gradients cleared, no optimizer step."""
    idx = list(range(min(cfg.batch_size, len(dataset))))
    with torch.random.fork_rng(devices=[dev] if dev.type == "cuda" else []):
        batch = torch.utils.data.default_collate([dataset[i] for i in idx])
        xs = batch["surface_points"].to(dev, torch.float32)
        xv = batch["volume_points"].to(dev, torch.float32)
        times = []
        for _ in range(repeats + 1):
            t0 = time.perf_counter()
            pred = model(xs)
            total_loss(pred, xs, xv, cfg, int(model.active.sum()))["loss"].backward()
            if dev.type == "cuda":
                torch.cuda.synchronize(dev)
            times.append(time.perf_counter() - t0)
    model.zero_grad(set_to_none=True)
    return float(np.median(times[1:]))  # the first pass pays one-off costs


def describe_budget(b: Budget, step_seconds: float | None = None) -> str:
    """One line: what the run will cost."""
    text = (f"{b.total_steps} steps = {b.epochs} epochs x {b.steps_per_epoch} steps "
            f"({b.num_shapes} training shapes)")
    if step_seconds is not None:
        text += f", about {b.total_steps * step_seconds / 60:.1f} min at {step_seconds:.3f} s/step (measured here)"
    return text


# Keys that shape the network's weights: a checkpoint can initialise a run only when they agree.
ARCHITECTURE_KEYS = ("num_centres", "num_neighbours", "width", "patch_hidden", "encoder_layers", "decoder_layers",
                     "heads", "mlp_ratio", "architecture", "kappa_max")


def with_architecture_of(cfg: Config, path: str | Path, assignments: list[str] | tuple[str, ...] = ()) -> Config:
    """`cfg` with the architecture keys (ARCHITECTURE_KEYS) of checkpoint `path`, except those the user's overrides
    `assignments` (``--set``) name: they are set on purpose, and initialize_from refuses them when they differ from
    the file's. A fine-tuning run of a checkpoint trained with, say, kappa_max=14 then needs no `--set kappa_max=14`."""
    theirs = Config.from_dict(read_checkpoint(path, "cpu")["config"], source=f"{path} (config)")
    keep = assigned_keys(assignments)
    return cfg.replace(**{k: getattr(theirs, k) for k in ARCHITECTURE_KEYS if k not in keep})


def initialize_from(model, cfg: Config, path: str | Path) -> tuple[str | None, int | None]:
    """Load the weights and the pruning mask `active` of checkpoint `path` into `model` (fine-tuning: the same
    latents, so each cuboid index keeps its meaning). Its architecture keys must equal cfg's.
    -> (the kind of network it holds (checkpoints.network_schedule), which the fine-tuned run inherits; the κ_min
    it was trained to, None when its meta does not say)."""
    src = read_checkpoint(path, "cpu")
    theirs = Config.from_dict(src["config"], source=f"{path} (config)")
    diff = [k for k in ARCHITECTURE_KEYS if getattr(theirs, k) != getattr(cfg, k)]
    if diff:
        pairs = ", ".join(f"{k}={getattr(theirs, k)!r} (here {getattr(cfg, k)!r})" for k in diff)
        raise ValueError(f"{path}: cannot initialise this network from it: its {pairs}; train with the same values")
    state = {k: (v.float() if v.is_floating_point() else v) for k, v in src["model"].items()}  # shipped: float16
    load_weights(model, state, path)
    trained_to = (src.get("meta") or {}).get("kappa_min")
    return network_schedule(src), (int(trained_to) if isinstance(trained_to, (int, float)) else None)


def prune_decision(max_gamma: torch.Tensor, threshold: float, kappa_min: int) -> torch.Tensor:
    """Which active latents to keep: max gamma over the training shapes >= threshold, never fewer than kappa_min.

    max_gamma (M,) -> keep (M,) bool. When fewer than kappa_min would stay, the kappa_min latents of largest
    max gamma stay (ties: lower position first). Never prunes when M <= kappa_min.
    """
    keep = max_gamma >= threshold
    M = max_gamma.numel()
    if M <= kappa_min:
        return torch.ones_like(keep)
    if int(keep.sum()) < kappa_min:
        order = torch.sort(max_gamma, descending=True, stable=True).indices
        keep = torch.zeros_like(keep)
        keep[order[:kappa_min]] = True
    return keep


# DECISION: a fine-tuning run (init, Γ held at κ_min) asked for fewer cuboids than its checkpoint was trained to
# (κ_min below the checkpoint's, e.g. `--set kappa_min=6` on the 7-cuboid human network) first drops the surplus
# latents itself, one at a time, each time the one whose removal raises L_rec = λ_surf L_surf + λ_vol L_vol least on
# the training shapes (one forward pass over them per candidate: seconds for a finished network).
# Left to L_abs, which latent went depended on the seed (a human lost a leg); by L_rec every seed keeps every part
# (evidence: docs/results.md#the-papers-count).
REDUCE_SHAPES = 64  # the first training shapes decide which latents go (fixed samples and FPS starts)


@torch.no_grad()
def reduce_latents(model, cfg: Config, dataset, kappa_min: int, device) -> list[int]:
    """Deactivate active latents of `model` until kappa_min remain, greedily: each time the one without which
    L_rec on the first REDUCE_SHAPES training shapes is lowest. -> the global indices dropped, in order."""
    n = min(len(dataset), REDUCE_SHAPES)
    items = [dataset[i] for i in range(n)]
    xs = torch.stack([it["surface_points"] for it in items]).to(device, torch.float32)
    xv = torch.stack([it["volume_points"] for it in items]).to(device, torch.float32)
    was_training = model.training
    model.eval()

    def rec_loss() -> float:
        total = 0.0
        for b in range(0, n, cfg.batch_size):
            shapes = range(b, min(n, b + cfg.batch_size))
            x, v = xs[b:b + cfg.batch_size], xv[b:b + cfg.batch_size]
            gens, start = seeded_starts(x.shape[1], [(cfg.seed, i) for i in shapes], device)
            terms = total_loss(model(x, start=start), x, v, cfg, kappa_min, generators=gens)
            total += float(reconstruction_loss(terms, cfg)) * len(x)
        return total / n

    dropped = []
    while int(model.active.sum()) > kappa_min:
        idx = model.active_index().tolist()
        losses = []
        for m in idx:
            model.active[m] = False
            losses.append(rec_loss())
            model.active[m] = True
        least = idx[int(np.argmin(losses))]  # the latent missed least
        model.active[least] = False
        dropped.append(least)
    model.train(was_training)
    return dropped


# -------------------------------------------------------------------------------------------------
# Keep-best: fine-tuning scored on held-out training shapes
# DECISION: the score is the hold-out IoU of the merged cuboids (abstraction.abstract_batch at the category's
# theta_merge, metrics.cuboid_iou), what `evaluate` reports and what a user judges by, rather than L_rec (the loss
# the steps lower anyway). It costs a forward pass and a 64^3 grid per held-out shape: 0.21 s a check of the 3 held-out
# real tables of data_samples/real on one thread (holdout_score), against 0.15 s a training step.
HOLDOUT_FRACTION = 0.2  # the share of each category's training shapes held out (at least 1, 0: keep-best off)
CHECK_EVERY = 250  # steps between checks (a check runs at the end of the epoch that reaches the step)
_HOLDOUT_SALT = 0x401D  # the hold-out draw's salt beside the seed (prepare.seeded_order), unlike the split's


def holdout_records(records: list[dict], fraction: float, seed: int) -> list[dict]:
    """The held-out training rows: per category, the first max(1, round(n * fraction)) of its n rows in the seeded
    order of prepare.seeded_order (salted), none of a category with fewer than 2 rows (one must stay to train)."""
    from fine2coarse.data.prepare import seeded_order

    if not 0 <= fraction < 1:
        raise ValueError(f"holdout {fraction}: expected a share of the training shapes in [0, 1) (0: keep-best off)")
    held = []
    for group in seeded_order(records, seed, _HOLDOUT_SALT).values():
        if fraction > 0 and len(group) >= 2:
            held += group[:min(len(group) - 1, max(1, round(len(group) * fraction)))]
    return held


@dataclass
class HoldOut:
    """The keep-best bookkeeping of a fine-tuning run (it travels in the checkpoint's meta, so a resumed run goes on
    with it). shapes: the held-out shapes' arrays (surface_points, occupancy, source, category)."""

    fraction: float
    seed: int
    check_every: int
    sources: list[str]
    shapes: list[dict] = field(default_factory=list, repr=False)
    checks: list[dict] = field(default_factory=list)  # {"step", "iou"} in order, the start (step 0) first
    best: dict | None = None  # the best check so far (ties: the earlier one)
    kept: dict | None = None  # the check RUN/checkpoint.pt holds, once the run has ended

    def to_meta(self) -> dict:
        return {"fraction": self.fraction, "seed": self.seed, "check_every": self.check_every, "metric": "iou",
                "shapes": list(self.sources), "checks": list(self.checks), "best": self.best, "kept": self.kept}

    @classmethod
    def from_meta(cls, meta: dict) -> "HoldOut":
        return cls(float(meta["fraction"]), int(meta["seed"]), int(meta["check_every"]), list(meta["shapes"]),
                   checks=list(meta.get("checks") or []), best=meta.get("best"), kept=meta.get("kept"))

    def due(self, steps_before: int, steps_after: int, last: bool) -> bool:
        """Whether the epoch that took the run from steps_before to steps_after ends with a check."""
        return last or steps_after // self.check_every > steps_before // self.check_every

    def record(self, step: int, iou: float) -> bool:
        """Add a check; -> whether it is the new best (strictly above every earlier one)."""
        self.checks.append({"step": int(step), "iou": float(iou)})
        better = self.best is None or iou > self.best["iou"]
        if better:
            self.best = {"step": int(step), "iou": float(iou)}
        return better


@torch.no_grad()
def holdout_score(model, cfg: Config, shapes: list[dict], category: str | None) -> float:
    """Mean IoU of the merged cuboids (abstraction.abstract_batch, seed 0 as `evaluate`) over the held-out shapes;
    the model is left in the mode it was in and the global random state is untouched."""
    from fine2coarse.abstraction import abstract_batch
    from fine2coarse.metrics import cuboid_iou, ground_truth_occupancy

    was_training = model.training
    with torch.random.fork_rng(devices=[]):
        model.eval()
        abstractions = abstract_batch(model, cfg, shapes, category=category, seed=0)
        model.train(was_training)
    for s in shapes:
        s.setdefault("_occupancy", ground_truth_occupancy(s))
    return float(np.mean([cuboid_iou(ab.merged, s["_occupancy"]) for ab, s in zip(abstractions, shapes)]))


def _holdout_split(dataset, fraction: float, seed: int, sources: list[str] | None):
    """(the dataset without the held-out shapes, their arrays, their sources). sources: the held-out shapes of a
    resumed run (they must still be in the dataset); None: draw them (holdout_records)."""
    import copy

    if sources is None:
        held = holdout_records(dataset.records, fraction, seed)
    else:
        by_source = {r["source"]: r for r in dataset.records}
        missing = [s for s in sources if s not in by_source]
        if missing:
            raise ValueError(f"resume: the held-out shape(s) {missing[:3]} are not among the training shapes of the "
                             "dataset; resume with the same --data and --category")
        held = [by_source[s] for s in sources]
    keep = {id(r) for r in held}
    rest = copy.copy(dataset)
    rest.records, rest._cache = [r for r in dataset.records if id(r) not in keep], {}
    shapes = []
    for r in held:
        a = dataset.data.load(r)
        if len(a.get("occupancy", ())) == 0:
            raise ValueError(f"{dataset.data.path(r)}: no occupancy grid, which the hold-out IoU of keep-best needs; "
                             "prepare the dataset with occupancy, or turn keep-best off (--holdout 0)")
        shapes.append({"surface_points": a["surface_points"], "occupancy": a["occupancy"],
                       "source": str(a.get("source", r["source"])), "category": r["category"]})
    return rest, shapes, [r["source"] for r in held]


def _progress(total: int, initial: int, disable: bool):
    from tqdm.auto import tqdm  # the notebook bar inside Jupyter, the terminal bar elsewhere

    return tqdm(total=total, initial=initial, disable=disable, desc="train", unit="step", dynamic_ncols=True)


# -------------------------------------------------------------------------------------------------
def open_dataset(cfg: Config, data: str | Path, category: str | None, split: str = "train", train: bool = True):
    """The ShapeDataset of a prepared dataset folder, with the config's point counts; `data` =
    'procedural:CATEGORY[:LENGTH[:SEED[:MODE]]]' gives the on-the-fly variety corpus (data/corpus.py)."""
    from fine2coarse.data.corpus import is_procedural, open_procedural
    from fine2coarse.data.dataset import ShapeDataset

    if is_procedural(data):
        return open_procedural(data, cfg, category, split=split, train=train)

    return ShapeDataset(data, split=split, num_points=cfg.num_points, num_volume_points=cfg.num_volume_points,
                        train=train, seed=cfg.seed, category=category)


def _distributed() -> tuple[int, int, bool]:
    """(rank, world size, created); initialises the process group when torchrun started several processes.

    created: True when this call made the process group (train then also tears it down).
    """
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return 0, 1, False
    created = not dist.is_initialized()
    if created:
        backend = "nccl" if torch.cuda.is_available() and os.environ.get("F2C_DIST_BACKEND") != "gloo" else "gloo"
        dist.init_process_group(backend=backend)
    return dist.get_rank(), dist.get_world_size(), created


def _all_reduce(t: torch.Tensor, sent: list, op=dist.ReduceOp.SUM) -> None:
    """dist.all_reduce(t) in place; remembers a weak reference to t in `sent` (see _end_distributed)."""
    dist.all_reduce(t, op=op)
    sent.append(weakref.ref(t))


def _end_distributed(created: bool, sent: list, timeout: float = 10.0) -> None:
    """Leave the process group cleanly at the end of training.

    1. Barrier: every process waits until all are done (rank 0 writes the last checkpoint).
    2. Wait until the collectives' tensors are gone. A gloo worker thread drops its reference to a
       collective's tensors a moment after the collective completes, and freeing a tensor that has a Python
       object takes the GIL. When that moment comes after the interpreter began to shut down, the thread
       cannot take the GIL and the process aborts ("terminate called without an active exception",
       measured with torch 2.13 and gloo: 1 run in 20 to 40 on a busy 2-core machine). The caller has dropped its own
       references, so each weak reference in `sent` dies exactly when gloo lets go of the tensor.
    3. Destroy the process group if train made it.
    """
    dist.barrier()
    deadline = time.monotonic() + timeout
    while any(ref() is not None for ref in sent) and time.monotonic() < deadline:
        time.sleep(0.001)  # releases the GIL for the worker threads
    if created:
        dist.destroy_process_group()


def _locked(fn):
    """Run `fn(cfg, out, ...)` holding the lock of the run folder `out` (rank 0 only; see files.FolderLock)."""
    import functools

    @functools.wraps(fn)
    def with_lock(cfg, out, *args, **kwargs):
        if int(os.environ.get("RANK", "0")) != 0:
            return fn(cfg, out, *args, **kwargs)
        with FolderLock(out, "train"):
            return fn(cfg, out, *args, **kwargs)

    return with_lock


@_locked
def train(
    cfg: Config,
    out: str | Path,
    data: str | Path | None = None,
    dataset=None,
    category: str | None = None,
    resume: bool = False,
    device: str | None = None,
    progress: bool = True,
    on_epoch_end: Callable[[int, Fine2CoarseNet, dict], None] | None = None,
    stop_after: int | None = None,
    announce: bool | None = None,
    init: str | Path | None = None,
    holdout: float | None = None,
    check_every: int | None = None,
) -> dict:
    """Train `cfg` on a prepared dataset folder `data` (or a ready `dataset`) and write RUN = `out`.

    category: train on one category (None = all). resume: continue from RUN/checkpoint.pt.
    device: 'cpu', 'cuda' or 'auto' (default cfg.device). on_epoch_end(epoch, model, record) is called on
    rank 0 after each epoch (for live plots). stop_after: stop after this many epochs of this call (to test
    resuming). init: start from the weights (and pruning mask, so the same latents) of this checkpoint instead of
    random ones, to fine-tune it on `data` (initialize_from). announce (default: progress): print what the run will
    cost (steps, epochs, estimated minutes, threads) before it starts; RUN/budget.json records it either way.
    holdout: with init, keep-best's share of held-out training shapes (e.g. HOLDOUT_FRACTION, the command's
    default; None or 0: off; a resumed run keeps its own), check_every: steps between its checks (default
    CHECK_EVERY); see HoldOut.
    Returns the last log record. Raises TrainingDiverged on a NaN/inf loss.
    """
    announce = progress if announce is None else announce
    run = start_run(cfg, Path(out), data, dataset, category, resume, device, init, announce, holdout, check_every)
    epochs, record = run.budget.epochs, {}
    last = epochs if stop_after is None else min(epochs, run.start_epoch + stop_after)
    bar = _progress(run.budget.total_steps, run.start_epoch * run.budget.steps_per_epoch, not progress or run.rank > 0)
    try:
        for epoch in range(run.start_epoch, last):
            t0 = time.perf_counter()
            target = target_at(epoch / epochs, cfg.schedule, cfg.kappa_max, run.kappa_min, cfg.schedule_span)
            stats = run_epoch(run, epoch, target.count, bar)
            active_after = prune(run, stats.max_gamma)
            record = epoch_record(run, epoch, target, stats, active_after, time.perf_counter() - t0)
            if run.rank == 0:
                spe = run.budget.steps_per_epoch
                if run.holdout is not None and run.holdout.due(epoch * spe, (epoch + 1) * spe, epoch == epochs - 1):
                    record.update(_check_holdout(run, epoch))
                save_training_checkpoint(run.checkpoint, run.model, run.optimizer, run.scheduler, cfg, epoch + 1,
                                         run_meta(run, epoch + 1))
                append_log(run.out, record)
                if on_epoch_end is not None:
                    on_epoch_end(epoch, run.model, record)
        if run.rank == 0 and run.holdout is not None and run.holdout.kept is None and last == epochs:
            _keep_best(run)
    finally:
        bar.close()
    if run.world > 1:
        run.net = stats = None  # drop our references: the DDP wrapper, the reduced tensors (_end_distributed)
        _end_distributed(run.created_group, run.sent)
    return record


@dataclass
class Run:
    """What one call of train() works with: the data, the network and its optimiser, the budget, the processes."""

    cfg: Config
    out: Path
    dataset: object
    kappa_min: int
    augmentation: Augmentation
    model: Fine2CoarseNet
    net: torch.nn.Module  # the model, or its DistributedDataParallel wrapper
    optimizer: torch.optim.Optimizer
    scheduler: torch.optim.lr_scheduler.LambdaLR
    budget: Budget
    start_epoch: int
    meta: dict  # goes into every checkpoint (with the epoch)
    device: torch.device
    rank: int
    world: int
    created_group: bool
    sent: list = field(default_factory=list)  # weak references to the collectives' tensors (_end_distributed)
    holdout: HoldOut | None = None  # keep-best (fine-tuning): the held-out shapes and the checks
    best_state: dict | None = None  # keep-best: the weights of holdout.best
    announce: bool = False

    @property
    def checkpoint(self) -> Path:
        return self.out / "checkpoint.pt"


def start_run(cfg: Config, out: Path, data, dataset, category: str | None, resume: bool, device: str | None,
              init, announce: bool, holdout: float | None = None, check_every: int | None = None) -> Run:
    """Everything before the first step: processes, device and threads, the checkpoint to resume, the data (less
    keep-best's held-out shapes), the network (seeded; from `init` or the checkpoint), AdamW with the warm-up +
    cosine schedule, and on rank 0 the run folder (config.yaml, budget.json, log.jsonl cut back to the resumed
    epoch) and keep-best's score of the start."""
    rank, world, created_group = _distributed()
    dev = _device(device or cfg.device, world)
    _set_threads(cfg, dev, announce and rank == 0)
    ckpt = read_training_checkpoint(out / "checkpoint.pt", cfg) if resume else None
    if dataset is None:
        if data is None:
            raise ValueError("train: give a prepared dataset folder (--data) or a dataset")
        dataset = open_dataset(cfg, data, category)
    dataset, ho = _start_holdout(cfg, dataset, ckpt, init, holdout, check_every, announce and rank == 0)
    if len(dataset) < world:
        raise ValueError(f"train: {len(dataset)} training shapes for {world} processes")
    kappa_min = cfg.kappa_min_for(category)
    augmentation = Augmentation.from_config(cfg)

    torch.manual_seed(cfg.seed)
    model = Fine2CoarseNet(cfg).to(dev)
    kind = cfg.schedule  # the kind of network (checkpoints.network_schedule): a fine-tuning run keeps its init's
    dropped = None
    if init is not None and ckpt is None:
        kind, trained_to = initialize_from(model, cfg, init)
        # Γ held at κ_min from the start, and fewer cuboids asked for than the checkpoint was trained to (a stage-1
        # network that has not pruned down to its own κ_min yet is left to L_abs, as in training)
        fewer = trained_to is not None and kappa_min < trained_to
        if cfg.schedule == "constant" and fewer and int(model.active.sum()) > kappa_min:
            dropped = reduce_latents(model, cfg, dataset, kappa_min, dev)
            if announce and rank == 0:
                print(f"train: {init} keeps {int(model.active.sum()) + len(dropped)} cuboids, kappa_min is "
                      f"{kappa_min}: dropped latent(s) {dropped}, the ones L_rec on the training shapes missed least")
    elif init is not None:  # resumed: the run recorded its kind (a run from before the key: ask the init file)
        kind = (ckpt.get("meta") or {}).get("network_schedule") or network_schedule(read_checkpoint(init, "cpu"))
        dropped = (ckpt.get("meta") or {}).get("dropped_latents")  # the mask itself comes back with the weights
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    budget = plan_budget(cfg, len(dataset), world)
    warmup, total = budget.warmup_steps, budget.total_steps
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda step: lr_factor(step, warmup, total))
    start_epoch = 0 if ckpt is None else restore_training_state(ckpt, model, opt, sched, out / "checkpoint.pt")
    net = model
    if world > 1:
        net = torch.nn.parallel.DistributedDataParallel(model, device_ids=[dev.index] if dev.type == "cuda" else None)
    meta = {"category": category, "kappa_min": kappa_min, "num_train_shapes": len(dataset), "world_size": world,
            "epochs": budget.epochs, "total_steps": budget.total_steps, "init": None if init is None else str(init),
            "network_schedule": kind, **({"dropped_latents": dropped} if dropped else {})}
    run = Run(cfg, out, dataset, kappa_min, augmentation, model, net, opt, sched, budget, start_epoch, meta, dev,
              rank, world, created_group, holdout=ho, announce=announce and rank == 0)
    if rank == 0:
        _write_run_folder(run, announce)
        if ho is not None:
            _resume_or_score_start(run, init)
    return run


def _start_holdout(cfg: Config, dataset, ckpt, init, holdout, check_every, say: bool):
    """(training dataset, HoldOut or None): a resumed run goes on with its recorded hold-out; a fresh fine-tuning
    run with a holdout share draws one (holdout_records), unless no shape can be spared."""
    if check_every is not None and int(check_every) <= 0:
        raise ValueError(f"check_every {check_every}: expected a number of steps > 0")
    recorded = (ckpt.get("meta") or {}).get("holdout") if ckpt is not None else None
    if recorded:
        ho = HoldOut.from_meta(recorded)
        for name, given, theirs in (("holdout", holdout, ho.fraction), ("check_every", check_every, ho.check_every)):
            if given is not None and float(given) != float(theirs):
                raise ValueError(f"resume: the run was started with {name} {theirs}, not {given}; resume with the same "
                                 "value or leave it out")
        dataset, ho.shapes, _ = _holdout_split(dataset, ho.fraction, ho.seed, ho.sources)
        return dataset, ho
    if ckpt is not None:
        if holdout:
            raise ValueError(f"resume: the run was started without keep-best; holdout {holdout} cannot be added now")
        return dataset, None
    fraction = 0.0 if holdout is None else float(holdout)
    if fraction <= 0:
        if not 0 <= fraction < 1:
            raise ValueError(f"holdout {fraction}: expected a share of the training shapes in [0, 1) (0: off)")
        return dataset, None
    if init is None:
        raise ValueError(f"holdout {fraction}: keep-best chooses among fine-tuning checks (--init CKPT); training from "
                         "random weights keeps its last step (leave --holdout out)")
    if not (hasattr(dataset, "records") and hasattr(dataset, "data")):
        raise ValueError(f"holdout {fraction}: keep-best needs a prepared dataset folder (--data DATASET)")
    rest, shapes, sources = _holdout_split(dataset, fraction, cfg.seed, None)
    if not sources:
        if say:
            print(f"train: keep-best off: {len(dataset)} training shape(s), too few to hold one out per category")
        return dataset, None
    return rest, HoldOut(fraction, cfg.seed, int(check_every or CHECK_EVERY), sources, shapes)


def _state_copy(model) -> dict:
    return {k: v.detach().clone() for k, v in model.state_dict().items()}


def _save_best(run: Run) -> None:
    """RUN/best.pt: the weights of the best check so far (a checkpoint for inference; a resumed run reads it)."""
    from fine2coarse.checkpoints import export_checkpoint

    best = run.holdout.best
    epoch = best["step"] // run.budget.steps_per_epoch
    export_checkpoint({"model": run.best_state, "config": run.cfg.to_dict(), "epoch": epoch,
                       "meta": {**run.meta, "holdout_step": best["step"], "holdout_iou": best["iou"]}},
                      run.out / "best.pt", half=False)


def _write_holdout(run: Run) -> None:
    from fine2coarse.files import write_json

    write_json(run.out / "holdout.json", run.holdout.to_meta())


def _resume_or_score_start(run: Run, init) -> None:
    """Keep-best before the first step: score the start (step 0), or, resumed, read back the best weights so far."""
    ho = run.holdout
    if ho.kept is not None:  # the run has ended: RUN/checkpoint.pt holds the kept weights
        return
    if ho.checks:
        path = run.out / "best.pt"
        if not path.is_file():
            raise FileNotFoundError(f"{path}: the best weights of the run's keep-best are missing; cannot resume it "
                                    "(train again with --overwrite)")
        run.best_state = {k: (v.float() if v.is_floating_point() else v)
                          for k, v in read_checkpoint(path, "cpu")["model"].items()}
        if run.announce:
            print(f"train: keep-best resumed: {len(ho.sources)} held-out shapes, best so far hold-out IoU "
                  f"{100 * ho.best['iou']:.1f} % at step {ho.best['step']}")
        return
    iou = holdout_score(run.model, run.cfg, ho.shapes, run.meta.get("category"))
    ho.record(0, iou)
    run.best_state = _state_copy(run.model)
    _save_best(run)
    _write_holdout(run)
    if run.announce:
        n = len(ho.sources) + len(run.dataset)
        print(f"train: keep-best: held out {len(ho.sources)} of {n} training shapes ({100 * ho.fraction:.0f} %, "
              f"seed {ho.seed}; listed in {run.out / 'holdout.json'}), not trained on; hold-out IoU of the start "
              f"({init}) {100 * iou:.1f} %, checked every {ho.check_every} steps; the best check is kept")


def _check_holdout(run: Run, epoch: int) -> dict:
    """Score the network on the held-out shapes after `epoch`; a new best replaces RUN/best.pt. -> log keys."""
    ho, step = run.holdout, (epoch + 1) * run.budget.steps_per_epoch
    iou = holdout_score(run.model, run.cfg, ho.shapes, run.meta.get("category"))
    if ho.record(step, iou):
        run.best_state = _state_copy(run.model)
        _save_best(run)
    _write_holdout(run)
    out = {"holdout_iou": iou}
    if epoch == run.budget.epochs - 1:
        out.update(kept_step=ho.best["step"], kept_holdout_iou=ho.best["iou"])
    return out


def run_meta(run: Run, epochs_done: int) -> dict:
    """The meta of RUN/checkpoint.pt after `epochs_done` epochs (with keep-best's bookkeeping)."""
    return {**run.meta, "epoch": epochs_done, **({"holdout": run.holdout.to_meta()} if run.holdout else {})}


def _keep_best(run: Run) -> None:
    """The end of a keep-best run: RUN/checkpoint.pt gets the best check's weights (the last step's go to
    RUN/last.pt when they are not the best), best.pt goes, and one line says what was kept and why."""
    from fine2coarse.checkpoints import export_checkpoint

    ho, epochs, last_step = run.holdout, run.budget.epochs, run.budget.total_steps
    ho.kept = dict(ho.best)
    if ho.best["step"] != last_step:
        last_iou = next((c["iou"] for c in reversed(ho.checks) if c["step"] == last_step), None)
        export_checkpoint({"model": run.model.state_dict(), "config": run.cfg.to_dict(), "epoch": epochs,
                           "meta": {**run.meta, "epoch": epochs, "holdout_step": last_step,
                                    "holdout_iou": last_iou}}, run.out / "last.pt", half=False)
        load_weights(run.model, run.best_state, run.out / "best.pt")
    save_training_checkpoint(run.checkpoint, run.model, run.optimizer, run.scheduler, run.cfg, epochs,
                             run_meta(run, epochs))
    (run.out / "best.pt").unlink(missing_ok=True)
    _write_holdout(run)
    if run.announce:
        print(f"train: {keep_best_line(ho, last_step)}")


def keep_best_line(ho: HoldOut, last_step: int) -> str:
    """What keep-best kept and why, in one line."""
    start, kept = ho.checks[0], ho.kept or ho.best
    others = ho.checks[1:]
    best_other = max(others, key=lambda c: c["iou"]) if others else None
    n = len(ho.sources)
    if kept["step"] == 0:
        why = (f"no check of the {len(others)} did better (best {100 * best_other['iou']:.1f} % at step "
               f"{best_other['step']}; the last step's weights are in last.pt)" if best_other else "no check ran")
        return f"kept the start: hold-out IoU {100 * start['iou']:.1f} % on {n} held-out shapes; {why}"
    tail = "" if kept["step"] == last_step else "; the last step's weights are in last.pt"
    return (f"kept step {kept['step']} of {last_step}: hold-out IoU {100 * kept['iou']:.1f} % against "
            f"{100 * start['iou']:.1f} % at the start on {n} held-out shapes{tail}")


def _device(device: str, world: int) -> torch.device:
    """The training device; with several processes on CUDA, this process's GPU (LOCAL_RANK)."""
    dev = resolve_device(device)
    if dev.type == "cuda" and world > 1:
        dev = torch.device("cuda", int(os.environ.get("LOCAL_RANK", "0")))
        torch.cuda.set_device(dev)
    return dev


def _set_threads(cfg: Config, dev: torch.device, say: bool) -> None:
    """torch's CPU threads (fine2coarse.threads decides when cfg.threads is 0); say: print the note about them."""
    threads, note = choose_threads(cfg.threads) if dev.type == "cpu" else (cfg.threads, "")
    if dev.type == "cpu" and wait_policy_note():
        note = (note + "; " if note else "") + wait_policy_note()
    if threads > 0:
        torch.set_num_threads(threads)
    if note and say:
        print(f"train: {note}", file=sys.stderr)


def _write_run_folder(run: Run, announce: bool) -> None:
    """RUN/config.yaml, RUN/log.jsonl without the epochs not yet done, RUN/budget.json (and the announcement)."""
    run.out.mkdir(parents=True, exist_ok=True)
    run.cfg.save(run.out / "config.yaml")
    _truncate_log(run.out / "log.jsonl", run.start_epoch)
    step_s = estimate_step_seconds(run.model, run.dataset, run.cfg, run.device) if announce else None
    plan = {**run.budget._asdict(), "step_seconds_estimate": step_s, "threads": torch.get_num_threads()}
    (run.out / "budget.json").write_text(json.dumps(plan, indent=2) + "\n")
    if announce:
        threads = torch.get_num_threads()
        print(f"train: {describe_budget(run.budget, step_s)}; {threads} torch thread(s)", file=sys.stderr)


class EpochStats(NamedTuple):
    """What an epoch measured, summed over every process: active latents during the epoch, max gamma per latent
    over the training shapes (M,), and sums (len(LOSS_TERMS) + 2,) float64: each loss term x shapes, the number of
    cuboids with gamma > 0.5, the number of shapes."""

    active: int
    max_gamma: torch.Tensor
    sums: torch.Tensor


def run_epoch(run: Run, epoch: int, count: int, bar) -> EpochStats:
    """One pass over the training shapes in the epoch's seeded batches (_epoch_batches; each process takes its
    share), one optimisation step each with the abstraction loss asking for `count` cuboids."""
    cfg, dev, world = run.cfg, run.device, run.world
    run.sent[:] = [ref for ref in run.sent if ref() is not None]  # tensors of collectives (weak references)
    if hasattr(run.dataset, "set_epoch"):
        run.dataset.set_epoch(epoch)
    run.model.train()
    M = int(run.model.active.sum())
    max_gamma = torch.zeros(M, device=dev)
    sums = torch.zeros(len(LOSS_TERMS) + 2, dtype=torch.float64, device=dev)  # terms, #gamma>0.5, #shapes
    batches = _epoch_batches(len(run.dataset), cfg.batch_size, world, cfg.seed, epoch)
    shares = [torch.tensor_split(idx, world)[run.rank].tolist() for idx in batches]
    loader = make_loader(run.dataset, batches=shares, num_workers=cfg.num_workers, seed=cfg.seed)
    for step, (idx, mine, batch) in enumerate(zip(batches, shares, loader)):
        pred, terms = train_step(run, batch, mine, len(idx), count, epoch, step)
        with torch.no_grad():
            g = pred["existence"].detach()
            max_gamma = torch.maximum(max_gamma, g.max(0).values)
            n = len(mine)
            sums[: len(LOSS_TERMS)] += torch.stack([terms[k].detach().double() for k in LOSS_TERMS]) * n
            sums[-2] += (g > 0.5).sum().double()
            sums[-1] += n
        bar.update(1)
        bar.set_postfix(loss=f"{terms['loss'].item():.4f}", L_surf=f"{terms['L_surf'].item():.4f}",
                        L_vol=f"{terms['L_vol'].item():.4f}", L_abs=f"{terms['L_abs'].item():.3f}",
                        active=M, target=count)
    if world > 1:
        _all_reduce(max_gamma, run.sent, op=dist.ReduceOp.MAX)
        _all_reduce(sums, run.sent)
    return EpochStats(M, max_gamma, sums)


def train_step(run: Run, batch: dict, mine: list[int], batch_shapes: int, count: int, epoch: int,
               step: int) -> tuple[dict, dict]:
    """One AdamW step on this process's share `mine` (shape indices) of a batch of `batch_shapes` shapes:
    augment, predict (FPS started at a seeded point per shape), L = lambda_vol L_vol + lambda_surf L_surf +
    lambda_abs L_abs(count). -> (prediction, loss terms)."""
    cfg, dev, world = run.cfg, run.device, run.world
    xs = batch["surface_points"].to(dev, torch.float32)
    xv = batch["volume_points"].to(dev, torch.float32)
    xs, xv = augment_batch(run.augmentation, xs, xv, cfg.seed, epoch, mine)
    gens, start = seeded_starts(xs.shape[1], [(cfg.seed, epoch, i) for i in mine], dev)
    pred = run.net(xs, start=start)
    terms = total_loss(pred, xs, xv, cfg, count, generators=gens)
    loss = terms["loss"]
    # Scale so that the processes' mean gradient is the gradient of the mean over the whole batch.
    scaled = loss * (len(mine) * world / batch_shapes)
    _stop_if_diverged(run, loss, epoch, step)
    run.optimizer.zero_grad(set_to_none=True)
    scaled.backward()
    run.optimizer.step()
    run.scheduler.step()
    return pred, terms


def _stop_if_diverged(run: Run, loss: torch.Tensor, epoch: int, step: int) -> None:
    """TrainingDiverged when the loss of any process is NaN or infinite (every process stops at the same step)."""
    bad = torch.tensor([0.0 if torch.isfinite(loss) else 1.0], device=run.device)
    if run.world > 1:
        _all_reduce(bad, run.sent)
    if bad.item() > 0:
        good = (f"the last good checkpoint {run.checkpoint} ({epoch} epochs completed)" if run.checkpoint.is_file()
                else "no checkpoint (none was written yet)")
        raise TrainingDiverged(f"loss became {loss.item()} at epoch {epoch} step {step}; stopped, keeping {good}")


def prune(run: Run, max_gamma: torch.Tensor) -> int:
    """Pruning (paper, end of "Abstraction loss"): mask the latents l_c^m whose gamma stayed below
    cfg.prune_threshold on every training shape of the epoch (never below kappa_min). -> active latents after."""
    keep = prune_decision(max_gamma, run.cfg.prune_threshold, run.kappa_min)
    return run.model.prune(keep)


def epoch_record(run: Run, epoch: int, target: Target, stats: EpochStats, active_after: int, seconds: float) -> dict:
    """The epoch's line of RUN/log.jsonl (the module docstring lists the keys)."""
    means = (stats.sums[: len(LOSS_TERMS)] / stats.sums[-1]).tolist()
    return {
        "epoch": epoch,
        "steps_done": (epoch + 1) * run.budget.steps_per_epoch,
        "phi": epoch / run.budget.epochs,
        "target_count": target.count,
        "target_gamma": target.gamma,
        "active_latents": stats.active,
        "active_after_pruning": active_after,
        "mean_cuboids": float(stats.sums[-2] / stats.sums[-1]),
        **dict(zip(LOSS_TERMS, means)),
        "lr": run.optimizer.param_groups[0]["lr"],
        "seconds": seconds,
    }


def append_log(out: Path, record: dict) -> None:
    """Append one record to RUN/log.jsonl (a torn line of a killed run is dropped on resume: _truncate_log)."""
    with open(out / "log.jsonl", "a") as f:
        f.write(json.dumps(record) + "\n")


def _epoch_batches(n: int, batch_size: int, world: int, seed: int, epoch: int) -> list[torch.Tensor]:
    """The epoch's batches of shape indices: a seeded permutation cut into batches of batch_size.

    A trailing batch with fewer shapes than processes is dropped (every process needs at least one).
    """
    perm = torch.randperm(n, generator=torch.Generator().manual_seed(mix_seed(seed, epoch, 0x5EED)))
    batches = list(torch.split(perm, batch_size))
    return [b for b in batches if len(b) >= world]


def _truncate_log(path: Path, start_epoch: int) -> None:
    """Drop log lines of epochs >= start_epoch (a run that stopped after logging but before its checkpoint)
    and a torn last line (a run killed while writing it)."""
    if not path.is_file():
        return
    keep = [r for r in read_jsonl(path) if isinstance(r, dict) and isinstance(r.get("epoch"), int)
            and r["epoch"] < start_epoch]
    write_jsonl(path, keep)


def read_log(run: str | Path) -> list[dict]:
    """The records of RUN/log.jsonl (a torn last line of a killed run is skipped)."""
    path = Path(run) / "log.jsonl"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no training log")
    return read_jsonl(path)


def existing_run(out: str | Path) -> str | None:
    """What a run folder already holds ("checkpoint.pt after 30 epochs", "log.jsonl"), None when it holds no run."""
    out = Path(out)
    ckpt, log = out / "checkpoint.pt", out / "log.jsonl"
    if ckpt.is_file():
        epochs = len(read_jsonl(log)) if log.is_file() else None
        return "checkpoint.pt" + (f" after {epochs} epochs" if epochs else "")
    if log.is_file() and log.stat().st_size > 0:
        return "log.jsonl"
    return None


def check_run_folder(out: str | Path, resume: bool, overwrite: bool) -> None:
    """Refuse to train into a folder that holds a run unless resuming it or replacing it was asked for.

    With overwrite, the old run's checkpoint, log, snapshots and keep-best files are removed first, so a new run
    that stops early never leaves the old checkpoint beside the new log.
    """
    out = Path(out)
    if resume and overwrite:
        raise ValueError("--resume and --overwrite: give one (continue the run, or replace it)")
    if resume:
        return
    held = existing_run(out)
    if held is None:
        return
    if not overwrite:
        raise ValueError(f"{out} already holds a run ({held}); pass --resume to continue it or --overwrite to "
                         "replace it, or choose another --out")
    for name in ("checkpoint.pt", "log.jsonl", "snapshots.json", "holdout.json", "best.pt", "last.pt"):
        (out / name).unlink(missing_ok=True)
