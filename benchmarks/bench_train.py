"""Training-step speed and memory of the network and its losses (`make bench`, or `python benchmarks/bench_train.py`).

For the `cpu` and `paper` presets (paper: batch 16, 2048 points):
  * seconds per training step (forward + backward + AdamW), at 1 thread and at torch's default thread count;
  * the step split into encoder, transformers (ViT 1, ViT 2, heads) and loss, each timed forward + backward;
  * achieved GFLOP/s of the step (FLOPs counted by torch.utils.flop_counter) against a plain matmul of the
    model's dominant shapes measured in the same run;
  * peak resident memory (ru_maxrss) after each preset;
and X->P distances analytic (geometry.point_cuboid_distance) versus sampled (Eq. 4): time and agreement;
and, for the cpu preset at 1 thread on data_samples, where a training step goes (bench_step_breakdown:
data, augmentation, encoder, transformers, losses, optimizer, pruning, checkpoint and log per step).
`python benchmarks/bench_train.py --breakdown [DATASET CATEGORY]` runs only that part.
"""

from __future__ import annotations

import json
import resource
import sys
import time

import torch

from fine2coarse import geometry, losses
from fine2coarse.config import preset
from fine2coarse.model import build_model


def _clouds(B: int, N: int, seed: int = 0):
    """Points on / in a random union of 6 boxes per shape: X_S (B, N, 3), X_V (B, N, 3)."""
    g = torch.Generator().manual_seed(seed)
    r = geometry.normalize_quaternion(torch.randn(B, 6, 4, generator=g))
    t = (torch.rand(B, 6, 3, generator=g) - 0.5) * 0.5
    s = 0.04 + 0.12 * torch.rand(B, 6, 3, generator=g)
    J = -(-N // 6)
    xs = geometry.sample_surface(r, t, s, J, generator=g).reshape(B, -1, 3)[:, :N]
    xv = geometry.sample_volume(r, t, s, J, generator=g).reshape(B, -1, 3)[:, :N]
    return xs.contiguous(), xv.contiguous()


def _timeit(fn, repeat: int) -> float:
    fn()  # warm-up
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _matmul_rate(m: int, k: int, n: int, repeat: int = 5) -> float:
    a, b = torch.randn(m, k), torch.randn(k, n)
    sec = _timeit(lambda: a @ b, repeat)
    return 2 * m * k * n / sec / 1e9


def _step_parts(model, xs, xv, cfg, count):
    """The parts of a training step, each as a function that runs its forward and backward on its own:
    (encoder: points -> f_l; transformers and heads: fixed f_l -> cuboid parameters; losses: fixed predictions
    -> L). xs, xv: (B, N, 3) surface and volume points; count: the target number of cuboids."""
    f_l = model.encode(xs).detach().requires_grad_()

    def encoder():
        model.zero_grad()
        model.encode(xs).sum().backward()

    def transformers():
        model.zero_grad()
        pred = model.heads(model.cuboid_features(f_l))
        sum(pred[k].sum() for k in ("translation", "half_size", "rotation", "existence_logit")).backward()

    with torch.no_grad():
        pred0 = model(xs)
    leaves = {k: v.detach().requires_grad_() for k, v in pred0.items() if k != "index"}

    def loss_part():
        p = dict(leaves)
        p["existence"] = torch.sigmoid(p["existence_logit"])
        losses.total_loss(p, xs, xv, cfg, count)["loss"].backward()

    return encoder, transformers, loss_part


def bench_preset(name: str, repeat: int) -> dict:
    cfg = preset(name)
    torch.manual_seed(0)
    model = build_model(cfg).train()
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr)
    B = cfg.batch_size
    xs, xv = _clouds(B, cfg.num_points)
    count = cfg.kappa_max // 2

    def step():
        pred = model(xs)
        loss = losses.total_loss(pred, xs, xv, cfg, count)["loss"]
        opt.zero_grad()
        loss.backward()
        opt.step()

    out: dict = {"batch_size": B, "num_points": cfg.num_points, "cuboids": cfg.kappa_max}
    default_threads = torch.get_num_threads()
    for threads in sorted({1, default_threads}):
        torch.set_num_threads(threads)
        out[f"step_seconds_{threads}_threads"] = _timeit(step, repeat)
    torch.set_num_threads(default_threads)
    out["threads_default"] = default_threads

    # The split, each part forward + backward on its own.
    encoder, transformers, loss_part = _step_parts(model, xs, xv, cfg, count)
    out["encoder_seconds"] = _timeit(encoder, repeat)
    out["transformers_seconds"] = _timeit(transformers, repeat)
    out["loss_seconds"] = _timeit(loss_part, repeat)

    from torch.utils.flop_counter import FlopCounterMode

    with FlopCounterMode(display=False) as fc:
        step()
    flops = fc.get_total_flops()
    step_sec = out[f"step_seconds_{default_threads}_threads"]
    out["step_gflop"] = flops / 1e9
    out["step_gflops_per_s"] = flops / step_sec / 1e9
    # Plain matmuls of the model's dominant shapes, same threads, same run.
    T = cfg.num_centres + cfg.kappa_max
    hidden = int(round(cfg.width * cfg.mlp_ratio))
    rows, ph = B * cfg.num_centres * cfg.num_neighbours, cfg.patch_hidden
    out["matmul_gflops_per_s"] = {
        f"transformer_mlp ({B * T}x{cfg.width})@({cfg.width}x{hidden})": _matmul_rate(B * T, cfg.width, hidden),
        f"patch_mlp ({rows}x{ph})@({ph}x{ph})": _matmul_rate(rows, ph, ph),
        "square 2048^3": _matmul_rate(2048, 2048, 2048, 3),
    }
    best_same_shape = max(v for k, v in out["matmul_gflops_per_s"].items() if not k.startswith("square"))
    out["fraction_of_matmul_rate"] = out["step_gflops_per_s"] / best_same_shape
    out["peak_rss_mb_so_far"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return out


def bench_step_breakdown(repeat: int, data=None, category: str = "chair") -> dict:
    """Where one cpu-preset training step goes, at 1 thread, on a prepared dataset (default data_samples):
    data (4 items + collate), augmentation, encoder / transformers / loss (each forward + backward), the
    AdamW step, the whole step as train() runs it, and the per-epoch work (pruning decision, checkpoint,
    log line) divided by the steps of an epoch. Seconds per step, median of `repeat` timings."""
    import os
    import tempfile
    from pathlib import Path

    from timing import median_seconds

    from fine2coarse.data.augment import Augmentation, augment_batch
    from fine2coarse.data.dataset import SAMPLES
    from fine2coarse.files import atomic_torch_save
    from fine2coarse.train import open_dataset, plan_budget, prune_decision

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    cfg = preset("cpu")
    ds = open_dataset(cfg, data or SAMPLES, category)
    budget = plan_budget(cfg, len(ds))
    torch.manual_seed(0)
    model = build_model(cfg).train()
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr)
    B = cfg.batch_size
    idx = list(range(B))
    count = cfg.kappa_max // 2
    aug = Augmentation(scale=0.2, mirror=0.5, rotate=10.0)

    def fetch():
        return torch.utils.data.default_collate([ds[i] for i in idx])

    batch = fetch()
    xs, xv = batch["surface_points"], batch["volume_points"]
    out = {"dataset": str(data or SAMPLES), "category": category, "train_shapes": len(ds),
           "steps_per_epoch": budget.steps_per_epoch, "threads": 1}
    t = {"data": median_seconds(fetch, repeat * 3),
         "augmentation": median_seconds(lambda: augment_batch(aug, xs, xv, 0, 0, idx), repeat * 3)}

    encoder, transformers, loss_part = _step_parts(model, xs, xv, cfg, count)

    def optimizer():
        opt.step()

    for name, fn in (("encoder", encoder), ("transformers", transformers), ("losses", loss_part)):
        fn()
        t[name] = median_seconds(fn, repeat)
    model.zero_grad()
    model(xs).get("translation").sum().backward()
    t["optimizer"] = median_seconds(optimizer, repeat * 3)

    def full_step():
        b = fetch()
        x, v = b["surface_points"], b["volume_points"]
        loss = losses.total_loss(model(x), x, v, cfg, count)["loss"]
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()

    full_step()
    t["whole_step"] = median_seconds(full_step, repeat)
    kept = losses.CPU_NEAREST
    losses.CPU_NEAREST = "matmul"  # the chunked distance-matrix path, for comparison
    try:
        t["whole_step_matmul_nearest"] = median_seconds(full_step, repeat)
    finally:
        losses.CPU_NEAREST = kept
    M = int(model.active.sum())
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "checkpoint.pt"

        def state():
            return {"model": model.state_dict(), "optimizer": opt.state_dict(), "config": cfg.to_dict()}

        per_epoch = {
            "pruning": median_seconds(lambda: prune_decision(torch.rand(M), cfg.prune_threshold, 8), repeat * 3),
            "checkpoint": median_seconds(lambda: atomic_torch_save(state(), path), repeat),
            "log_line": median_seconds(lambda: open(os.path.join(tmp, "log.jsonl"), "a").write("{}\n"), repeat * 3),
        }
    for k, v in per_epoch.items():
        t[f"{k}_per_step"] = v / budget.steps_per_epoch
    out["seconds_per_step"] = {k: round(v, 5) for k, v in t.items()}
    parts = ("data", "encoder", "transformers", "losses", "optimizer")
    out["parts_sum_vs_whole_step"] = round(sum(t[k] for k in parts) / t["whole_step"], 3)
    out["share_of_whole_step"] = {k: round(t[k] / t["whole_step"], 3) for k in t if not k.startswith("whole_step")}
    out["load_average_1min"] = round(os.getloadavg()[0], 2)
    torch.set_num_threads(threads)
    return out


def bench_distances(quick: bool) -> dict:
    """X->P distances for paper sizes: analytic versus sampled (Eq. 4), time and agreement."""
    B, N, M = (4, 1024, 64) if quick else (16, 2048, 128)
    J = 4096 // M
    g = torch.Generator().manual_seed(1)
    r = geometry.normalize_quaternion(torch.randn(B, M, 4, generator=g))
    t = (torch.rand(B, M, 3, generator=g) - 0.5) * 0.6
    s = 0.02 + 0.1 * torch.rand(B, M, 3, generator=g)
    X = torch.rand(B, N, 3, generator=g) - 0.5
    gamma = torch.rand(B, M, generator=g)
    prim = geometry.sample_surface(r, t, s, J, generator=g)
    out = {"shape": f"B={B} N={N} M={M} J={J}"}
    out["analytic_seconds"] = _timeit(lambda: geometry.point_cuboid_distance(X, r, t, s), 3)
    out["sampled_seconds"] = _timeit(lambda: losses.sample_distances(prim, X), 3)
    exact = geometry.point_cuboid_distance(X, r, t, s)
    sampled = losses.sample_distances(prim, X)[1]
    out["mean_abs_difference"] = float((sampled - exact).abs().mean())
    out["mean_exact_distance"] = float(exact.mean())
    la, ls = losses.points_to_primitives(exact, gamma), losses.points_to_primitives(sampled, gamma)
    out["eq3_relative_difference"] = float(((ls - la).abs() / la).mean())
    # The largest temporary of the sampled path: one chunk of the (B, n, M*J) distance matrix.
    n = max(1, min(N, losses.CHUNK_ELEMENTS // (B * M * J)))
    out["largest_chunk_mb"] = B * n * M * J * 4 / 2**20
    out["naive_BMJN3_tensor_mb"] = B * M * J * N * 3 * 4 / 2**20
    return out


def run(quick: bool = False) -> dict:
    repeat = 1 if quick else 3
    result = {"distances": bench_distances(quick), "cpu": bench_preset("cpu", repeat),
              "cpu_step_breakdown": bench_step_breakdown(repeat * 3)}
    result["paper"] = bench_preset("smoke" if quick else "paper", repeat)
    if quick:
        result["paper"]["note"] = "quick run: the smoke preset stands in for the paper preset"
    return result


if __name__ == "__main__":
    if "--breakdown" in sys.argv:
        rest = sys.argv[sys.argv.index("--breakdown") + 1:]
        print(json.dumps(bench_step_breakdown(9, *(rest[:1] or [None]), *rest[1:2]), indent=1))
    else:
        print(json.dumps(run("--quick" in sys.argv), indent=1))
