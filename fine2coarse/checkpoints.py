"""Checkpoints: read one (weights only), load its model, save one atomically, find them in a folder.

    >>> model, cfg, meta = load_model("data_samples/checkpoints/chair.pt")                     # doctest: +SKIP
    >>> find_checkpoint("data_samples/checkpoints", "chair")                  # fine to coarse    # doctest: +SKIP
    >>> find_checkpoint("data_samples/checkpoints", "chair", FIXED_COUNT)     # the baseline      # doctest: +SKIP
    >>> find_fixed_count("runs/chair/checkpoint.pt")     # the baseline beside a checkpoint, or None  # doctest: +SKIP

A checkpoint is a dictionary written with torch.save:
    model       the network's state dict, with the pruning mask `active` (shipped files: float16)
    config      Config.to_dict() of the run
    meta        category (None: trained on several), kappa_min, epoch, world_size, ... (train.py)
    epoch       epochs completed
  and, in a training checkpoint (RUN/checkpoint.pt, which resumes), optimizer, scheduler and rng: the
  global RNG states of torch, numpy and Python (rng_state), as tensors, numbers, lists and dicts.

Trust: every read is ``torch.load(weights_only=True)``: tensors, numbers, strings, lists and dicts only, so a
crafted file runs no code. A file that is not a checkpoint (a pickle of other objects, a truncated or random
file, a dictionary without `model` and `config`) is one line, "PATH: not a fine2coarse checkpoint (why)".
Writes go through files.atomic_torch_save: a reader sees the old file or the new one, never half of one.

Finding checkpoints: ONE convention, used by evaluate, demo, course and the notebooks.
    What a checkpoint is comes from its contents, never from its file name:
        category = meta["category"]      (None: trained on several categories)
        schedule = meta["network_schedule"], else config["schedule"]  (the target function Gamma that made the
                   network's count, schedules.KINDS; network_schedule)
    The fixed-count baseline is a checkpoint whose schedule is "constant" (FIXED_COUNT: Gamma = kappa_min from
    epoch 0); a fine-to-coarse checkpoint is one with any other schedule (FINE_TO_COARSE). The category must be
    equal: None asks for a checkpoint trained on several categories.
    When several checkpoints qualify, the file name is a hint: the one named as scripts/make_checkpoints.py names
    the shipped files (`<category>.pt`, `<category>_fixed_count.pt`, conventional_name) is taken. When the name
    does not decide either, finding refuses with a ValueError that lists the candidates (name one explicitly),
    rather than take one of them by an order nobody chose.
    Unreadable *.pt files in a folder are skipped with a one-line reason on stderr.
    DECISION: a fine-tuning run (`train --init CKPT`) is the kind of network CKPT was, whatever its own schedule:
    the recipe fine-tunes with Gamma held at kappa_min (schedule=constant), and a fine-to-coarse network held at
    its final count is still fine-to-coarse, not a fixed-count baseline. train records it as
    meta["network_schedule"] (inherited from CKPT); files without that key (older ones) go by their config.
"""

from __future__ import annotations

import random
import sys
from pathlib import Path
from typing import NamedTuple

import numpy as np
import torch

from fine2coarse.config import Config
from fine2coarse.files import atomic_torch_save
from fine2coarse.model import Fine2CoarseNet

FIXED_COUNT = "constant"  # the schedule of the fixed-count baseline (schedules.target_count)
FINE_TO_COARSE = "fine-to-coarse"  # a schedule selector: every schedule but FIXED_COUNT
FIXED_COUNT_SUFFIX = "_fixed_count"  # the shipped baseline's file name: <category>_fixed_count.pt


def resolve_device(device: str | torch.device = "auto") -> torch.device:
    """The device a checkpoint's model goes to (and a run trains on): 'auto' -> cuda when available, else cpu."""
    if isinstance(device, torch.device):
        return device
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if device == "cuda" and not torch.cuda.is_available():
        raise ValueError("device 'cuda' requested but torch sees no CUDA device; use --device cpu or auto")
    return torch.device(device)


# -------------------------------------------------------------------------------------------------
# Reading and loading
def read_checkpoint(path: str | Path, device="cpu") -> dict:
    """The checkpoint dictionary, with a clear error for a missing or foreign file.

    Loaded with ``torch.load(weights_only=True)``: tensors, numbers, strings, lists and dicts only, so
    a crafted file cannot run code. Anything else (a pickle of other objects, a truncated or random
    file, a dictionary without `model` and `config`) raises ValueError
    "PATH: not a fine2coarse checkpoint (why)".
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such checkpoint")
    try:
        ckpt = torch.load(path, map_location=resolve_device(device), weights_only=True)
    except Exception as e:  # noqa: BLE001 - a truncated, random or foreign file: every failure is the same answer
        why = _load_failure(e)
        hint = ("; a training checkpoint of an older fine2coarse? Convert it with "
                f"python scripts/upgrade_checkpoint.py {path}") if "GLOBAL numpy" in why else ""
        raise ValueError(f"{path}: not a fine2coarse checkpoint ({why}){hint}") from None
    if not isinstance(ckpt, dict):
        raise ValueError(f"{path}: not a fine2coarse checkpoint (it holds a {type(ckpt).__name__}, not a dictionary)")
    for key, kind in (("model", dict), ("config", dict)):
        if key not in ckpt:
            raise ValueError(f"{path}: not a fine2coarse checkpoint (no '{key}' entry)")
        if not isinstance(ckpt[key], kind):
            raise ValueError(f"{path}: not a fine2coarse checkpoint ('{key}' is a {type(ckpt[key]).__name__})")
    if ckpt.get("meta") is not None and not isinstance(ckpt["meta"], dict):
        raise ValueError(f"{path}: not a fine2coarse checkpoint ('meta' is a {type(ckpt['meta']).__name__})")
    return ckpt


def _load_failure(e: Exception) -> str:
    """One line on why torch.load refused a file."""
    text = str(e)
    if "Weights only load failed" in text:
        why = next((ln.strip() for ln in text.splitlines() if "Unsupported" in ln or "unsupported" in ln), "")
        why = why.split(". ")[0] if why else "it holds Python objects other than tensors"
        return f"refused to unpickle: {why[:200]}"
    first = text.strip().splitlines()[0] if text.strip() else ""
    return f"{type(e).__name__}: {first[:200]}" if first else type(e).__name__


# The config fields named in a shape-mismatch message, in order of preference.
_SHAPE_FIELDS = ("width", "kappa_max", "patch_hidden", "num_centres", "num_neighbours", "heads", "encoder_layers",
                 "decoder_layers")


def load_weights(model: Fine2CoarseNet, state: dict, path: str | Path = "checkpoint") -> None:
    """model.load_state_dict(state), or ValueError naming how the file's weights differ from the model its
    config builds ("built for width 64, file has width 128")."""
    own = model.state_dict()
    missing = sorted(set(own) - set(state))
    extra = sorted(set(state) - set(own))
    if missing or extra:
        raise ValueError(
            f"{path}: its weights do not match its config (the network built from the config "
            + (f"needs {missing[:3]}{' ...' if len(missing) > 3 else ''}, absent from the file" if missing else "")
            + ("; " if missing and extra else "")
            + (f"has no {extra[:3]}{' ...' if len(extra) > 3 else ''}, present in the file" if extra else "") + ")"
        )
    cfg = model.cfg.to_dict()
    for key, t in own.items():
        v = state[key]
        if not isinstance(v, torch.Tensor):
            raise ValueError(f"{path}: weight '{key}' is a {type(v).__name__}, expected a tensor")
        if tuple(v.shape) != tuple(t.shape):
            for a, b in zip(tuple(t.shape) + (None,) * 4, tuple(v.shape) + (None,) * 4):
                if a != b:
                    names = [f for f in _SHAPE_FIELDS if cfg.get(f) == a]
                    if names and b is not None:
                        raise ValueError(f"{path}: its weights do not match its config: built for {names[0]} {a}, "
                                         f"file has {names[0]} {b} (weight '{key}' {tuple(v.shape)}, expected "
                                         f"{tuple(t.shape)})")
                    break
            raise ValueError(f"{path}: its weights do not match its config: weight '{key}' has shape "
                             f"{tuple(v.shape)}, the config builds {tuple(t.shape)}")
    model.load_state_dict(state)


def load_model(path: str | Path, device: str | torch.device = "cpu") -> tuple[Fine2CoarseNet, Config, dict]:
    """(model in eval mode on `device`, its Config, meta) from a checkpoint written by training.

    meta holds at least `category` (None when trained on several) and `epoch` (epochs completed).
    """
    dev = resolve_device(device)
    ckpt = read_checkpoint(path, dev)
    cfg = Config.from_dict(ckpt["config"], source=f"{path} (config)")
    model = Fine2CoarseNet(cfg)
    load_weights(model, ckpt["model"], path)
    model.to(dev).eval()
    meta = dict(ckpt.get("meta") or {})
    meta.setdefault("category", None)
    meta["epoch"] = int(ckpt.get("epoch", meta.get("epoch", 0)))
    return model, cfg, meta


# -------------------------------------------------------------------------------------------------
# Training checkpoints: save every epoch, resume
def rng_state() -> dict:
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


def set_rng_state(state: dict) -> None:
    """Restore the global RNG states that rng_state recorded."""
    torch.set_rng_state(state["torch"])
    n = state["numpy"]
    keys = n["keys"].numpy().astype(np.uint32)
    np.random.set_state((n["kind"], keys, n["pos"], n["has_gauss"], n["cached_gaussian"]))
    p = state["python"]
    random.setstate((p["version"], tuple(p["state"]), p["gauss"]))
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def save_training_checkpoint(path: str | Path, model, optimizer, scheduler, cfg: Config, epoch: int,
                             meta: dict) -> None:
    """Write RUN/checkpoint.pt atomically: everything a run needs to continue after `epoch` epochs (resume)."""
    atomic_torch_save({
        "model": model.state_dict(), "optimizer": optimizer.state_dict(), "scheduler": scheduler.state_dict(),
        "config": cfg.to_dict(), "rng": rng_state(), "epoch": epoch, "meta": meta,
    }, path)


# Config keys a resumed run may change: where and how fast it runs, not what it computes.
RESUME_FREE_KEYS = ("device", "threads", "num_workers")


def read_training_checkpoint(path: str | Path, cfg: Config) -> dict:
    """The training checkpoint at `path`, to resume a run of `cfg`: it must exist, hold the optimiser state and
    have been written with the same config (apart from RESUME_FREE_KEYS)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: nothing to resume (train without --resume first)")
    ckpt = read_checkpoint(path, "cpu")
    if not all(k in ckpt for k in ("optimizer", "scheduler", "rng", "epoch")):
        raise ValueError(f"{path}: holds no optimiser state: it was exported for inference; train a new "
                         f"run or resume RUN/checkpoint.pt")
    saved = Config.from_dict(ckpt["config"], source=str(path))
    diff = sorted(k for k, v in cfg.to_dict().items() if saved.to_dict()[k] != v and k not in RESUME_FREE_KEYS)
    if diff:
        raise ValueError(f"{path}: its config differs from the requested one in {diff}; resume with the same config")
    return ckpt


def restore_training_state(ckpt: dict, model, optimizer, scheduler, path: str | Path = "checkpoint") -> int:
    """Put a training checkpoint's weights, optimiser, scheduler and RNG states back. -> epochs completed."""
    load_weights(model, ckpt["model"], path)
    optimizer.load_state_dict(ckpt["optimizer"])
    scheduler.load_state_dict(ckpt["scheduler"])
    set_rng_state(ckpt["rng"])
    return int(ckpt["epoch"])


def half_precision(state: dict) -> dict:
    """A state dict's floating-point tensors in float16 (the shipped files stay small); load_model copies them
    back into the float32 network."""
    return {k: v.half() if v.is_floating_point() else v for k, v in state.items()}


def export_checkpoint(ckpt: dict, path: str | Path, meta: dict | None = None, half: bool = True) -> None:
    """Write the inference part of a training checkpoint to `path` atomically: model (float16 with `half`),
    config, epoch and meta updated with `meta`; no optimiser state (it cannot resume)."""
    small = {k: ckpt[k] for k in ("model", "config", "epoch", "meta")}
    small["meta"] = {**small["meta"], **(meta or {})}
    if half:
        small["model"] = half_precision(small["model"])
    atomic_torch_save(small, path)


# -------------------------------------------------------------------------------------------------
# Finding checkpoints (the convention is in the module docstring)
class CheckpointInfo(NamedTuple):
    """What identifies a checkpoint file: its category (None: several) and its schedule (network_schedule)."""

    path: Path
    category: str | None
    schedule: str | None
    epoch: int


def network_schedule(ckpt: dict) -> str | None:
    """The schedule that made this checkpoint's network (see the module docstring): meta["network_schedule"] (a
    fine-tuning run inherits its --init checkpoint's), else config["schedule"]."""
    return (ckpt.get("meta") or {}).get("network_schedule") or ckpt["config"].get("schedule")


_INFO: dict = {}  # (resolved path, inode, size, mtime) -> (category, schedule, epoch): a file read once per version


def checkpoint_info(path: str | Path) -> CheckpointInfo:
    """The category and schedule of the checkpoint at `path` (read_checkpoint's errors when it is none)."""
    path = Path(path)
    st = path.stat() if path.is_file() else None
    key = None if st is None else (str(path.resolve()), st.st_ino, st.st_size, st.st_mtime_ns)
    if key not in _INFO:
        ckpt = read_checkpoint(path)
        Config.from_dict(ckpt["config"], source=f"{path} (config)")  # a bad config is a reason to skip the file
        meta = ckpt.get("meta") or {}
        _INFO[key] = (meta.get("category") or None, network_schedule(ckpt),
                      int(ckpt.get("epoch", meta.get("epoch", 0)) or 0))
    return CheckpointInfo(path, *_INFO[key])


def list_checkpoints(folder: str | Path, recursive: bool = True, quiet: bool = False) -> list[CheckpointInfo]:
    """Every readable checkpoint (*.pt) in `folder` (and its subfolders when recursive), sorted by path.
    Unreadable files are skipped, each with a one-line reason on stderr unless quiet."""
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: no such folder of checkpoints")
    paths = sorted(folder.rglob("*.pt") if recursive else folder.glob("*.pt"))
    return _readable(paths, quiet)


def _readable(paths, quiet: bool) -> list[CheckpointInfo]:
    out = []
    for path in paths:
        try:
            out.append(checkpoint_info(path))
        except (ValueError, FileNotFoundError) as e:
            if not quiet:
                print(f"skipped {e}", file=sys.stderr)
    return out


def matches(info: CheckpointInfo, category: str | None, schedule: str | None = FINE_TO_COARSE) -> bool:
    """Whether a checkpoint is of `category` and `schedule` (FINE_TO_COARSE: any but FIXED_COUNT; None: any)."""
    if info.category != category:
        return False
    if schedule is None:
        return True
    if schedule == FINE_TO_COARSE:
        return info.schedule != FIXED_COUNT
    return info.schedule == schedule


def conventional_name(category: str | None, schedule: str | None = FINE_TO_COARSE) -> str | None:
    """The file name scripts/make_checkpoints.py gives such a checkpoint (`chair.pt`, `chair_fixed_count.pt`),
    None where it names none (several categories, another schedule)."""
    if category is None:
        return None
    if schedule == FIXED_COUNT:
        return f"{category}{FIXED_COUNT_SUFFIX}.pt"
    if schedule == FINE_TO_COARSE:
        return f"{category}.pt"
    return None


def choose(candidates: list[CheckpointInfo], category: str | None, schedule: str | None, where: str) -> Path | None:
    """The one checkpoint of `candidates` of that category and schedule; None when there is none.

    Several: the one with the conventional name, or ValueError listing them (see the module docstring).
    """
    found = [c for c in candidates if matches(c, category, schedule)]
    if len(found) <= 1:
        return found[0].path if found else None
    named = [c for c in found if c.path.name == conventional_name(category, schedule)]
    if len(named) == 1:
        return named[0].path
    what = _describe(category, schedule)
    raise ValueError(f"{where}: {len(found)} {what} checkpoints ({', '.join(str(c.path) for c in found)}) and "
                     f"the file names do not decide; name the checkpoint to use explicitly")


def _describe(category: str | None, schedule: str | None) -> str:
    kind = {FINE_TO_COARSE: "fine-to-coarse", FIXED_COUNT: "fixed-count (schedule=constant)", None: "any-schedule"}
    return (f"{kind.get(schedule, f'schedule={schedule}')} "
            f"{'multi-category' if category is None else repr(category)}")


def find_checkpoint(folder: str | Path, category: str | None, schedule: str | None = FINE_TO_COARSE,
                    recursive: bool = True, missing_ok: bool = False) -> Path | None:
    """The checkpoint of `category` trained with `schedule` in `folder` (and its subfolders when recursive).

    schedule: FINE_TO_COARSE (default: any but constant), FIXED_COUNT ("constant": the fixed-count baseline),
    another schedules.KINDS name, or None (any). Several candidates: module docstring. None found:
    FileNotFoundError naming the folder, or None with missing_ok.
    """
    found = choose(list_checkpoints(folder, recursive), category, schedule, str(folder))
    if found is None and not missing_ok:
        raise FileNotFoundError(f"{folder}: no {_describe(category, schedule)} checkpoint (*.pt) here")
    return found


def check_init(path: str | Path, cfg: Config, category: str | None) -> list[str]:
    """What fine-tuning checkpoint `path` with `cfg` on `category` would find (`train --init`): ValueError for what
    cannot work (a kappa_min above the latents the checkpoint keeps active: fine-tuning adds no latent), and the
    lines to print for what works but may not be meant (another category, a schedule that starts above the active
    count, a fixed-count network fine-tuned fine to coarse)."""
    ckpt = read_checkpoint(path, "cpu")
    meta = ckpt.get("meta") or {}
    active = ckpt["model"].get("active")
    n_active = int(active.sum()) if isinstance(active, torch.Tensor) else None
    kappa_min = cfg.kappa_min_for(category)
    if n_active is not None and kappa_min > n_active:
        raise ValueError(f"{path}: keeps {n_active} active cuboid latents, kappa_min is {kappa_min}; expected "
                         f"kappa_min <= {n_active} (fine-tuning only keeps or drops latents)")
    notes = []
    theirs = meta.get("category") or None
    if theirs != category:
        notes.append(f"{path} was trained on {theirs or 'several categories'!s}; fine-tuning it on "
                     f"{category or 'every category'}")
    kind = network_schedule(ckpt)
    if cfg.schedule != FIXED_COUNT and n_active is not None and cfg.kappa_max > n_active:
        notes.append(f"{path} keeps {n_active} active latents; schedule {cfg.schedule} starts Gamma at kappa_max "
                     f"{cfg.kappa_max}, above them (fine-tuning usually holds kappa_min: --set schedule=constant)")
    if kind == FIXED_COUNT and cfg.schedule != FIXED_COUNT:
        notes.append(f"{path} is a fixed-count network (schedule constant); the run stays one (network_schedule)")
    return notes


def find_fixed_count(checkpoint: str | Path, category: str | None = None) -> Path | None:
    """The fixed-count baseline beside the checkpoint `checkpoint`, None when there is none.

    Looked for where scripts/make_checkpoints.py and `fine2coarse train` put them: a *.pt file in the same
    folder, or RUN/checkpoint.pt of a sibling run folder; category: the checkpoint's own (meta) unless given.
    Several: the module docstring's rule.
    """
    checkpoint = Path(checkpoint)
    if category is None:
        category = checkpoint_info(checkpoint).category
    here = checkpoint.parent
    paths = {p.resolve(): p for p in sorted(here.glob("*.pt")) + sorted(here.parent.glob("*/checkpoint.pt"))}
    paths.pop(checkpoint.resolve(), None)  # each file once (here/checkpoint.pt matches both patterns), not itself
    return choose(_readable(paths.values(), quiet=True), category, FIXED_COUNT, f"beside {checkpoint}")
