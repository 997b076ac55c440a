"""Training the fine-to-coarse network (paper, "Hyper-Parameters", "Abstraction loss").

    budget (plan_budget): `epochs`, or with `steps` > 0 round(steps / steps_per_epoch) epochs, so that a
    collection of any size trains for about `steps` optimisation steps (printed, with the estimated minutes
    and the torch threads (fine2coarse.threads), and written to RUN/budget.json before the first step)
    for epoch e = 0 .. epochs-1:
        phi = e / epochs;  count = integer Gamma(min(phi / schedule_span, 1))   (schedules; span 1 = the paper)
        every batch: augment (data.augment: scale, mirror x, rotation about y; off unless configured),
                     L = lambda_vol L_vol + lambda_surf L_surf + lambda_abs L_abs(count)   (losses.total_loss)
                     AdamW step, learning rate: linear warm-up, then cosine annealing (per step)
        end of epoch: prune the active latents whose gamma < prune_threshold on every training shape
                      of the epoch (never below kappa_min), write RUN/checkpoint.pt and a line of RUN/log.jsonl

Files in RUN:
    config.yaml     the configuration
    budget.json     epochs, steps_per_epoch, total_steps, warmup_steps, estimated seconds per step, threads
    log.jsonl       one JSON object per epoch: epoch, steps_done, phi, target_count, active_latents, mean_cuboids, loss,
                    every named loss term, lr, seconds
    checkpoint.pt   written atomically every epoch: model (with the pruning mask `active`), optimizer,
                    scheduler, config, RNG states, epoch (= epochs completed), meta (category, ...); only
                    tensors, numbers, strings, lists and dicts (the RNG states too), so it loads with
                    torch.load(weights_only=True)
    .fine2coarse.lock  while training: the PID of the process writing RUN (fine2coarse.files.FolderLock)

A torn last line of log.jsonl (a killed run) is skipped by read_log and dropped when the run resumes.
`fine2coarse train` refuses a RUN that already holds a run unless --resume or --overwrite is given
(check_run_folder); the library's train() replaces it, as the notebooks rerun their cells.

Reproducibility: every random draw of an epoch comes from generators seeded by (seed, epoch, shape index):
the shuffle, the FPS start of each shape, the cuboid samples of each shape. So `resume` continues with
the same weights as an uninterrupted run, and several processes (DistributedDataParallel through
`torchrun`) compute the same update as one process with the whole batch.

Several GPUs or nodes: `torchrun --nproc_per_node=G -m fine2coarse train ...`. Each process takes its share
of every batch (batch_size is the global batch), gradients are averaged by DDP (nccl on CUDA, gloo on CPU or
when F2C_DIST_BACKEND=gloo), the pruning decision uses the maximum gamma over all processes, and rank 0
writes the files.
"""

from __future__ import annotations

import json
import math
import os
import random
import sys
import time
import weakref
from pathlib import Path
from typing import Callable, NamedTuple

import numpy as np
import torch
import torch.distributed as dist

from fine2coarse.config import Config
from fine2coarse.data.augment import Augmentation, augment_batch
from fine2coarse.files import FolderLock, atomic_torch_save, read_jsonl, write_jsonl
from fine2coarse.inference import load_weights, read_checkpoint, resolve_device
from fine2coarse.losses import total_loss
from fine2coarse.model import Fine2CoarseNet
from fine2coarse.threads import choose_threads, wait_policy_note
from fine2coarse.schedules import integer_count, schedule_progress, target_count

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


def initialize_from(model, cfg: Config, path: str | Path) -> None:
    """Load the weights and the pruning mask `active` of checkpoint `path` into `model` (fine-tuning: the same
    latents, so each cuboid index keeps its meaning). Its architecture keys must equal cfg's."""
    src = read_checkpoint(path, "cpu")
    theirs = Config.from_dict(src["config"], source=f"{path} (config)")
    diff = [k for k in ARCHITECTURE_KEYS if getattr(theirs, k) != getattr(cfg, k)]
    if diff:
        pairs = ", ".join(f"{k}={getattr(theirs, k)!r} (here {getattr(cfg, k)!r})" for k in diff)
        raise ValueError(f"{path}: cannot initialise this network from it: its {pairs}; train with the same values")
    state = {k: (v.float() if v.is_floating_point() else v) for k, v in src["model"].items()}  # shipped: float16
    load_weights(model, state, path)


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


def _rng_state() -> dict:
    """The global RNG states as tensors, lists and numbers, so the checkpoint loads with weights_only=True."""
    kind, keys, pos, has_gauss, gauss = np.random.get_state()
    version, words, python_gauss = random.getstate()
    state = {
        "torch": torch.get_rng_state(),
        "numpy": {"kind": str(kind), "keys": torch.from_numpy(np.asarray(keys, dtype=np.int64)), "pos": int(pos),
                  "has_gauss": int(has_gauss), "cached_gaussian": float(gauss)},
        "python": {"version": int(version), "state": [int(w) for w in words], "gauss": python_gauss},
    }
    if torch.cuda.is_available():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def _set_rng_state(state: dict) -> None:
    torch.set_rng_state(state["torch"])
    n = state["numpy"]
    np.random.set_state((n["kind"], n["keys"].numpy().astype(np.uint32), n["pos"], n["has_gauss"], n["cached_gaussian"]))
    p = state["python"]
    random.setstate((p["version"], tuple(p["state"]), p["gauss"]))
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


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
    def run(cfg, out, *args, **kwargs):
        if int(os.environ.get("RANK", "0")) != 0:
            return fn(cfg, out, *args, **kwargs)
        with FolderLock(out, "train"):
            return fn(cfg, out, *args, **kwargs)

    return run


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
) -> dict:
    """Train `cfg` on a prepared dataset folder `data` (or a ready `dataset`) and write RUN = `out`.

    category: train on one category (None = all). resume: continue from RUN/checkpoint.pt.
    device: 'cpu', 'cuda' or 'auto' (default cfg.device). on_epoch_end(epoch, model, record) is called on
    rank 0 after each epoch (for live plots). stop_after: stop after this many epochs of this call (to test
    resuming). init: start from the weights (and pruning mask, so the same latents) of this checkpoint instead of
    random ones, to fine-tune it on `data` (initialize_from). announce (default: progress): print what the run will cost (steps, epochs, estimated minutes,
    threads) before it starts; RUN/budget.json records it either way. Returns the last log record. Raises TrainingDiverged on a NaN/inf loss.
    """
    rank, world, created_group = _distributed()
    out = Path(out)
    dev = resolve_device(device or cfg.device)
    if dev.type == "cuda" and world > 1:
        dev = torch.device("cuda", int(os.environ.get("LOCAL_RANK", "0")))
        torch.cuda.set_device(dev)
    threads, thread_note = choose_threads(cfg.threads) if dev.type == "cpu" else (cfg.threads, "")
    if dev.type == "cpu" and wait_policy_note():
        thread_note = (thread_note + "; " if thread_note else "") + wait_policy_note()
    if threads > 0:
        torch.set_num_threads(threads)
    announce = progress if announce is None else announce
    if thread_note and announce and rank == 0:
        print(f"train: {thread_note}", file=sys.stderr)
    ckpt_path = out / "checkpoint.pt"
    ckpt = None
    if resume:
        if not ckpt_path.is_file():
            raise FileNotFoundError(f"{ckpt_path}: nothing to resume (train without --resume first)")
        ckpt = read_checkpoint(ckpt_path, "cpu")
        if not all(k in ckpt for k in ("optimizer", "scheduler", "rng", "epoch")):
            raise ValueError(f"{ckpt_path}: holds no optimiser state: it was exported for inference; train a new "
                             f"run or resume RUN/checkpoint.pt")
        saved = Config.from_dict(ckpt["config"], source=str(ckpt_path))
        diff = sorted(k for k, v in cfg.to_dict().items() if saved.to_dict()[k] != v and k not in ("device", "threads", "num_workers"))
        if diff:
            raise ValueError(f"{ckpt_path}: its config differs from the requested one in {diff}; resume with the same config")
    if dataset is None:
        if data is None:
            raise ValueError("train: give a prepared dataset folder (--data) or a dataset")
        dataset = open_dataset(cfg, data, category)
    if len(dataset) < world:
        raise ValueError(f"train: {len(dataset)} training shapes for {world} processes")
    kappa_min = cfg.kappa_min_for(category)
    augmentation = Augmentation.from_config(cfg)

    torch.manual_seed(cfg.seed)
    model = Fine2CoarseNet(cfg).to(dev)
    if init is not None and ckpt is None:
        initialize_from(model, cfg, init)
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    B = cfg.batch_size
    budget = plan_budget(cfg, len(dataset), world)
    epochs, steps_per_epoch = budget.epochs, budget.steps_per_epoch
    warmup, total = budget.warmup_steps, budget.total_steps
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda step: lr_factor(step, warmup, total))
    start_epoch = 0
    if ckpt is not None:
        load_weights(model, ckpt["model"], ckpt_path)
        opt.load_state_dict(ckpt["optimizer"])
        sched.load_state_dict(ckpt["scheduler"])
        _set_rng_state(ckpt["rng"])
        start_epoch = int(ckpt["epoch"])
    net = model
    if world > 1:
        net = torch.nn.parallel.DistributedDataParallel(model, device_ids=[dev.index] if dev.type == "cuda" else None)

    if rank == 0:
        out.mkdir(parents=True, exist_ok=True)
        cfg.save(out / "config.yaml")
        _truncate_log(out / "log.jsonl", start_epoch)
    meta = {"category": category, "kappa_min": kappa_min, "num_train_shapes": len(dataset), "world_size": world,
            "epochs": epochs, "total_steps": total, "init": None if init is None else str(init)}
    if rank == 0:
        step_s = estimate_step_seconds(model, dataset, cfg, dev) if announce else None
        plan = {**budget._asdict(), "step_seconds_estimate": step_s, "threads": torch.get_num_threads()}
        (out / "budget.json").write_text(json.dumps(plan, indent=2) + "\n")
        if announce:
            print(f"train: {describe_budget(budget, step_s)}; {torch.get_num_threads()} torch thread(s)", file=sys.stderr)
    bar = _progress(total, start_epoch * steps_per_epoch, disable=not progress or rank > 0)
    record: dict = {}
    sent: list = []
    try:
        last = epochs if stop_after is None else min(epochs, start_epoch + stop_after)
        for epoch in range(start_epoch, last):
            t0 = time.perf_counter()
            sent[:] = [ref for ref in sent if ref() is not None]  # tensors of collectives (weak references)
            phi = epoch / epochs
            phi_gamma = schedule_progress(phi, cfg.schedule_span)
            count = integer_count(target_count(phi_gamma, cfg.schedule, cfg.kappa_max, kappa_min), kappa_min, cfg.kappa_max)
            if hasattr(dataset, "set_epoch"):
                dataset.set_epoch(epoch)
            model.train()
            M = int(model.active.sum())
            max_gamma = torch.zeros(M, device=dev)
            sums = torch.zeros(len(LOSS_TERMS) + 2, dtype=torch.float64, device=dev)  # terms, #gamma>0.5, #shapes
            for step, idx in enumerate(_epoch_batches(len(dataset), B, world, cfg.seed, epoch)):
                mine = torch.tensor_split(idx, world)[rank].tolist()
                batch = torch.utils.data.default_collate([dataset[i] for i in mine])
                xs = batch["surface_points"].to(dev, torch.float32)
                xv = batch["volume_points"].to(dev, torch.float32)
                xs, xv = augment_batch(augmentation, xs, xv, cfg.seed, epoch, mine)
                gens = [torch.Generator(dev).manual_seed(mix_seed(cfg.seed, epoch, i)) for i in mine]
                start = torch.stack([torch.randint(xs.shape[1], (1,), generator=g, device=dev) for g in gens]).view(-1)
                pred = net(xs, start=start)
                terms = total_loss(pred, xs, xv, cfg, count, generators=gens)
                loss = terms["loss"]
                # Scale so that the processes' mean gradient is the gradient of the mean over the whole batch.
                scaled = loss * (len(mine) * world / len(idx))
                bad = torch.tensor([0.0 if torch.isfinite(loss) else 1.0], device=dev)
                if world > 1:
                    _all_reduce(bad, sent)
                if bad.item() > 0:
                    good = (f"the last good checkpoint {ckpt_path} ({epoch} epochs completed)" if ckpt_path.is_file()
                            else "no checkpoint (none was written yet)")
                    raise TrainingDiverged(f"loss became {loss.item()} at epoch {epoch} step {step}; stopped, keeping {good}")
                opt.zero_grad(set_to_none=True)
                scaled.backward()
                opt.step()
                sched.step()
                with torch.no_grad():
                    g = pred["existence"].detach()
                    max_gamma = torch.maximum(max_gamma, g.max(0).values)
                    n = len(mine)
                    sums[: len(LOSS_TERMS)] += torch.stack([terms[k].detach().double() for k in LOSS_TERMS]) * n
                    sums[-2] += (g > 0.5).sum().double()
                    sums[-1] += n
                bar.update(1)
                bar.set_postfix(loss=f"{loss.item():.4f}", L_surf=f"{terms['L_surf'].item():.4f}",
                                L_vol=f"{terms['L_vol'].item():.4f}", L_abs=f"{terms['L_abs'].item():.3f}",
                                active=M, target=count)
            if world > 1:
                _all_reduce(max_gamma, sent, op=dist.ReduceOp.MAX)
                _all_reduce(sums, sent)
            # Pruning (paper, end of "Abstraction loss"): mask l_c^m with gamma < threshold on every shape.
            keep = prune_decision(max_gamma, cfg.prune_threshold, kappa_min)
            active_after = model.prune(keep)
            means = (sums[: len(LOSS_TERMS)] / sums[-1]).tolist()
            record = {
                "epoch": epoch,
                "steps_done": (epoch + 1) * steps_per_epoch,
                "phi": phi,
                "target_count": count,
                "target_gamma": target_count(phi_gamma, cfg.schedule, cfg.kappa_max, kappa_min),
                "active_latents": M,
                "active_after_pruning": active_after,
                "mean_cuboids": float(sums[-2] / sums[-1]),
                **dict(zip(LOSS_TERMS, means)),
                "lr": opt.param_groups[0]["lr"],
                "seconds": time.perf_counter() - t0,
            }
            if rank == 0:
                meta_now = {**meta, "epoch": epoch + 1}
                atomic_torch_save({
                    "model": model.state_dict(), "optimizer": opt.state_dict(), "scheduler": sched.state_dict(),
                    "config": cfg.to_dict(), "rng": _rng_state(), "epoch": epoch + 1, "meta": meta_now,
                }, ckpt_path)
                with open(out / "log.jsonl", "a") as f:
                    f.write(json.dumps(record) + "\n")
                if on_epoch_end is not None:
                    on_epoch_end(epoch, model, record)
    finally:
        bar.close()
    if world > 1:
        net = bad = max_gamma = sums = None  # drop our references: the DDP wrapper, the reduced tensors
        _end_distributed(created_group, sent)
    return record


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

    With overwrite, the old run's checkpoint, log and snapshots are removed first, so a new run that stops
    early never leaves the old checkpoint beside the new log.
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
    for name in ("checkpoint.pt", "log.jsonl", "snapshots.json"):
        (out / name).unlink(missing_ok=True)
