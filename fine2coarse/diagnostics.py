"""Training diagnostics: where a run ended, judged on a set of shapes (the paper's claims about the result).

The paper's network ends with about kappa_min cuboids, none degenerate, each covering a part. The summaries
below measure that on the test split of a checkpoint's category (scripts/make_checkpoints.py writes them
into data_samples/checkpoints/summary.json; notebook 06 explains the counts):

    >>> summarize_abstraction(model, xs, labels)["mean_covering"]      # xs (B, N, 3), labels (B, N)  # doctest: +SKIP

summarize_abstraction predicts (inference.predict) and summarizes; summarize_prediction takes a prediction.

fit_along reads a run's log.jsonl instead: how well the training shapes were reconstructed, and with how many
cuboids, at fractions of the run (does the fine phase of fine-to-coarse fit finer than a fixed count at the same
step?):

    >>> fit_along(read_jsonl(RUN / "log.jsonl"), cfg)  # [{"at": 0.1, "count": 28, "rec": 0.14}, ...]  # doctest: +SKIP
"""

from __future__ import annotations

import torch

from fine2coarse.inference import predict
from fine2coarse.losses import reconstruction_loss
from fine2coarse.model import Fine2CoarseNet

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


# DECISION: the fit along a run is the reconstruction part of the training loss, L_rec = lambda_surf L_surf +
# lambda_vol L_vol (Eqs. 1-4 as weighted in total_loss, without lambda_abs L_abs, which depends on the count),
# averaged over the log's epochs in the last FIT_WINDOW of the steps before each fraction (one epoch is a few
# steps of a few shapes: noisy). It is measured on the training shapes while they are trained on, so it says how
# well the network fits with the cuboids it has, not how it generalises.
FIT_AT = (0.1, 0.2, 0.3, 0.5, 1.0)
FIT_WINDOW = 0.02


def fit_along(records: list, cfg, at=FIT_AT, window: float = FIT_WINDOW) -> list[dict]:
    """The fit of a run at fractions `at` of its steps, from its log records (train's log.jsonl, one per epoch).

    -> [{"at": q, "count": target count Gamma(phi) of the last epoch by q, "rec": mean L_rec of the epochs whose
    steps_done lies in ((q - window) S, q S]}, ...], S the run's last steps_done; ValueError without records."""
    rows = [r for r in records if "steps_done" in r and "L_surf" in r]
    if not rows:
        raise ValueError("fit_along: the log has no epoch records (expected steps_done, L_surf, L_vol per epoch)")
    total = rows[-1]["steps_done"]
    out = []
    for q in at:
        upto = [r for r in rows if r["steps_done"] <= q * total + 1e-9] or rows[:1]
        near = [r for r in upto if r["steps_done"] > (q - window) * total] or upto[-1:]
        rec = [reconstruction_loss(r, cfg) for r in near]
        out.append({"at": q, "count": int(upto[-1]["target_count"]), "rec": sum(rec) / len(rec)})
    return out
