"""Using a trained network: load a checkpoint, predict cuboids for point clouds.

    >>> model, cfg, meta = load_model("data_samples/checkpoints/chair.pt")       # doctest: +SKIP
    >>> out = predict(model, points)             # points (B, N, 3) in the normalised frame   # doctest: +SKIP
    >>> sets = predict_cuboid_sets(model, [pts_a, pts_b], sources=["a", "b"])   # doctest: +SKIP

`predict` returns every *active* latent's cuboid (unmerged): rotation (B, M, 4), translation (B, M, 3),
half_size (B, M, 3), existence (B, M) gamma, existence_logit (B, M) and index (M,), the global latent
index of each cuboid. The encoder runs in its deterministic mode (FPS from the point furthest from the
centroid), so the same points give the same cuboids.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from fine2coarse.config import Config
from fine2coarse.cuboids import CuboidSet
from fine2coarse.model import Fine2CoarseNet


def resolve_device(device: str | torch.device = "auto") -> torch.device:
    """'auto' -> cuda when available, else cpu."""
    if isinstance(device, torch.device):
        return device
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if device == "cuda" and not torch.cuda.is_available():
        raise ValueError("device 'cuda' requested but torch sees no CUDA device; use --device cpu or auto")
    return torch.device(device)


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


def model_device(model: torch.nn.Module) -> torch.device:
    return next(model.parameters()).device


@torch.no_grad()
def predict(model: Fine2CoarseNet, surface_points) -> dict[str, torch.Tensor]:
    """Cuboids of all active latents. surface_points (B, N, 3) tensor or array -> dict (see module docstring)."""
    pts = torch.as_tensor(surface_points, dtype=torch.float32, device=model_device(model))
    if pts.ndim == 2:
        pts = pts[None]
    if pts.ndim != 3 or pts.shape[-1] != 3:
        raise ValueError(f"predict: expected surface points of shape (B, N, 3), got {tuple(pts.shape)}")
    was_training = model.training
    model.eval()
    try:
        out = model(pts)  # eval mode: deterministic FPS
    finally:
        model.train(was_training)
    return out


def fit_point_count(points: np.ndarray, n: int, seed: int = 0) -> np.ndarray:
    """A fixed-size subset of a point cloud: n points without replacement (with replacement if fewer)."""
    points = np.asarray(points, dtype=np.float32)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
        raise ValueError(f"expected a non-empty point cloud of shape (P, 3), got {points.shape}")
    if len(points) == n:
        return points
    rng = np.random.default_rng(seed)
    idx = rng.choice(len(points), n, replace=len(points) < n)
    return points[np.sort(idx)]


def predict_cuboid_sets(
    model: Fine2CoarseNet,
    points_list,
    sources=None,
    centers=None,
    scales=None,
    batch_size: int = 16,
    num_points: int | None = None,
    seed: int = 0,
) -> list[CuboidSet]:
    """One unmerged CuboidSet (all active latents, with their gamma) per point cloud in the normalised frame.

    points_list: a sequence of (P_i, 3) arrays; each is brought to `num_points` (default cfg.num_points) by a
    seeded subset. sources / centers / scales (optional, one per cloud) are copied into the sets so that
    `CuboidSet.in_original_frame()` works.
    """
    n = num_points or model.cfg.num_points
    clouds = [fit_point_count(p, n, seed) for p in points_list]
    out: list[CuboidSet] = []
    for start in range(0, len(clouds), batch_size):
        batch = np.stack(clouds[start:start + batch_size])
        pred = predict(model, torch.from_numpy(batch))
        pred = {k: v.detach().cpu().double().numpy() for k, v in pred.items()}
        index = pred["index"].astype(np.int64)
        for b in range(len(batch)):
            i = start + b
            out.append(
                CuboidSet(
                    pred["rotation"][b], pred["translation"][b], pred["half_size"][b], pred["existence"][b], index,
                    source=sources[i] if sources is not None else "",
                    center=centers[i] if centers is not None else np.zeros(3),
                    scale=float(scales[i]) if scales is not None else 1.0,
                )
            )
    return out


# DECISIONS for judging where a run ends (the paper: about kappa_min cuboids, none degenerate, each a part).
# Every surface point goes to its nearest existing cuboid (distance to the cuboid's surface); then
#   empty:       an existing cuboid that is the nearest cuboid of fewer than EMPTY_SHARE of its shape's points.
#                It abstracts nothing: Eq. 1 weights a cuboid by its area, so once L_abs keeps more cuboids alive
#                than the shape has parts, the surplus ones shrink and cost (almost) nothing.
#   thin:        a non-empty cuboid whose smallest half-size is at most THIN_FACTOR x the head's floor
#                (cfg.min_half_size). Thin parts are real (a sled chair's tubes, a thin back, a table top).
#   degenerate:  a thin cuboid that is less than half as thick as the points it covers (their 5-95 % spread
#                along the cuboid's thinnest axis): a flat plate standing in for a thicker part, the failure of
#                the paper's surface-only ablation. A cuboid fitting a genuinely thin part is not degenerate.
EMPTY_SHARE = 0.01
THIN_FACTOR = 2.0
DEGENERATE_RATIO = 0.5


@torch.no_grad()
def summarize_abstraction(model: Fine2CoarseNet, surface_points, surface_labels=None, threshold: float = 0.5) -> dict:
    """How a trained network abstracts a set of shapes (the evidence that training ended where the paper ends).

    surface_points (B, N, 3); surface_labels (B, N) part ids (-1 unknown), optional. See summarize_prediction.
    """
    pred = predict(model, surface_points)
    return summarize_prediction(pred, surface_points, surface_labels, model.cfg.min_half_size, threshold)


@torch.no_grad()
def summarize_prediction(pred: dict, surface_points, surface_labels=None, min_half_size: float = 0.005,
                         threshold: float = 0.5) -> dict:
    """The summary of predicted cuboids (a `predict` dict: rotation (B, M, 4), translation (B, M, 3),
    half_size (B, M, 3), existence (B, M), index (M,)) on their shapes' surface points (B, N, 3).

    Returns (the terms are defined beside EMPTY_SHARE above)
      mean_cuboids, counts (B,): cuboids with gamma > threshold per shape
      mean_covering: the same without the empty cuboids; empty: how many existing cuboids are empty
      min_half_size: the smallest half-size of an existing cuboid
      thin, degenerate: how many non-empty cuboids are thin / degenerate; thin_half_size: the threshold
      with labels: purity (share of points whose cuboid's majority part, over all shapes, is their part) and
                   parts: {global index: points per part id} of the cuboids that received points.
    """
    from fine2coarse.geometry import point_cuboid_distance, to_local

    pts = torch.as_tensor(surface_points, dtype=torch.float32, device=pred["existence"].device)
    B, N, _ = pts.shape
    exist = pred["existence"] > threshold  # (B, M)
    M = exist.shape[1]
    counts = exist.sum(1)
    hs = pred["half_size"]
    floor = THIN_FACTOR * min_half_size
    out = {
        "mean_cuboids": float(counts.float().mean()),
        "counts": counts.tolist(),
        "min_half_size": float(hs[exist].min()) if bool(exist.any()) else float("nan"),
        "thin_half_size": floor,
    }
    if not bool(exist.any()):
        return {**out, "mean_covering": 0.0, "empty": 0, "thin": 0, "degenerate": 0}
    d = point_cuboid_distance(pts, pred["rotation"], pred["translation"], hs)  # (B, N, M)
    d = d.masked_fill(~exist[:, None, :], float("inf"))
    nearest = d.argmin(-1)  # (B, N)
    mine = nearest[:, :, None] == torch.arange(M, device=pts.device)  # (B, N, M): point n goes to cuboid m
    share = mine.float().mean(1)  # (B, M)
    covering = exist & (share >= EMPTY_SHARE)
    # thickness of the covered points along each cuboid's thinnest axis (5-95 % spread, halved)
    axis = hs.argmin(-1)  # (B, M)
    local = to_local(pts, pred["rotation"], pred["translation"])  # (B, N, M, 3)
    along = torch.gather(local, 3, axis[:, None, :, None].expand(B, N, M, 1)).squeeze(-1)  # (B, N, M)
    spread = torch.zeros(B, M, device=pts.device)
    for b, m in covering.nonzero().tolist():
        v = along[b, mine[b, :, m], m]
        spread[b, m] = (torch.quantile(v, 0.95) - torch.quantile(v, 0.05)) / 2
    smallest = hs.min(-1).values  # (B, M)
    thin = covering & (smallest <= floor)
    degenerate = thin & (smallest < DEGENERATE_RATIO * spread)
    out.update({
        "mean_covering": float(covering.sum(1).float().mean()),
        "empty": int((exist & ~covering).sum()),
        "thin": int(thin.sum()),
        "degenerate": int(degenerate.sum()),
    })
    if surface_labels is None:
        return out
    labels = torch.as_tensor(surface_labels, device=pts.device).long()
    known = labels >= 0
    L = int(labels.max()) + 1 if bool(known.any()) else 1
    table = torch.zeros(M, L, dtype=torch.long, device=pts.device)
    table.index_put_((nearest[known], labels[known]), torch.ones_like(labels[known]), accumulate=True)
    total = int(table.sum())
    out["purity"] = float(table.max(1).values.sum()) / total if total else float("nan")
    index = pred["index"].tolist()
    out["parts"] = {int(index[m]): table[m].tolist() for m in range(M) if int(table[m].sum()) > 0}
    return out
