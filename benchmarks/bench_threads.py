"""Two trainings side by side on one machine: seconds per cpu-preset step (`python benchmarks/bench_threads.py`).

A learner starts a second training (or runs a notebook) beside a first one. Each process takes every core
by default and OpenMP threads spin while they wait, so both slow down far more than 2x. This runs the
cpu-preset training step (forward, loss, backward, AdamW; batch 4, 1024 points, 32 cuboids) in K
processes at once, each for a fixed wall time, under these settings:

  solo_1 / solo_2            one process, 1 or 2 torch threads (torch's default wait policy)
  solo_2_passive             one process, 2 threads, OMP_WAIT_POLICY=PASSIVE (what `import fine2coarse` sets)
  pair_2x2_active            two processes, 2 threads each, OMP_WAIT_POLICY=ACTIVE (spinning waits)
  pair_2x2_passive           the same with OMP_WAIT_POLICY=PASSIVE
  pair_2x2_default           the same with the environment as it is (torch's own default policy)
  pair_1x1                   two processes, 1 thread each
  pair_auto                  two processes with threads=0 (fine2coarse.threads.choose_threads decides),
                             the second started while the first runs, torch's default wait policy
  pair_auto_passive          the same with OMP_WAIT_POLICY=PASSIVE

Reported: median seconds per step of each process and the machine's load when it started. On a shared
machine the numbers move with the other load; compare the settings of one run.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

WORKER = r"""
import json, os, sys, time, statistics
sys.path.insert(0, {root!r})
import torch
from fine2coarse import losses
from fine2coarse.config import preset
from fine2coarse.model import build_model
from fine2coarse.threads import choose_threads
threads = int(sys.argv[1]); seconds = float(sys.argv[2])
used, note = choose_threads(threads)
torch.set_num_threads(used)
cfg = preset("cpu"); torch.manual_seed(0)
model = build_model(cfg).train(); opt = torch.optim.AdamW(model.parameters(), lr=1e-3)
xs = torch.rand(cfg.batch_size, cfg.num_points, 3) - 0.5
xv = torch.rand(cfg.batch_size, cfg.num_volume_points, 3) - 0.5
times = []; t_end = time.perf_counter() + seconds
while time.perf_counter() < t_end or len(times) < 3:
    t0 = time.perf_counter()
    loss = losses.total_loss(model(xs), xs, xv, cfg, 16)["loss"]
    opt.zero_grad(); loss.backward(); opt.step()
    times.append(time.perf_counter() - t0)
    if len(times) >= 400: break
print(json.dumps({{"threads": used, "note": note, "steps": len(times), "median_step_s": statistics.median(times[1:])}}))
"""


def _launch(threads: int, seconds: float, policy: str | None) -> subprocess.Popen:
    env = dict(os.environ)
    for k in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        env.pop(k, None)  # let torch.set_num_threads decide
    if policy is None:
        env.pop("OMP_WAIT_POLICY", None)
    else:
        env["OMP_WAIT_POLICY"] = policy
    return subprocess.Popen([sys.executable, "-c", WORKER.format(root=str(ROOT)), str(threads), str(seconds)],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _collect(procs) -> list[dict]:
    out = []
    for p in procs:
        stdout, stderr = p.communicate()
        if p.returncode != 0:
            out.append({"error": stderr.strip().splitlines()[-1:]})
        else:
            out.append(json.loads(stdout.strip().splitlines()[-1]))
    return out


def setting(n: int, threads: int, seconds: float, policy: str | None, stagger: float = 0.0) -> dict:
    load = os.getloadavg()[0]
    procs = []
    for i in range(n):
        procs.append(_launch(threads, seconds, policy))
        if stagger and i < n - 1:
            time.sleep(stagger)
    return {"load_at_start": round(load, 2), "processes": _collect(procs)}


def run(quick: bool = False) -> dict:
    s = 4.0 if quick else 15.0
    res = {"cores": len(os.sched_getaffinity(0))}
    res["solo_1"] = setting(1, 1, s, None)
    res["solo_2"] = setting(1, 2, s, None)
    res["solo_2_passive"] = setting(1, 2, s, "PASSIVE")
    res["pair_2x2_default"] = setting(2, 2, s, None)
    res["pair_2x2_active"] = setting(2, 2, s, "ACTIVE")
    res["pair_2x2_passive"] = setting(2, 2, s, "PASSIVE")
    res["pair_1x1"] = setting(2, 1, s, None)
    res["pair_auto"] = setting(2, 0, s, None, stagger=3.0)
    res["pair_auto_passive"] = setting(2, 0, s, "PASSIVE", stagger=3.0)
    return res


if __name__ == "__main__":
    print(json.dumps(run("--quick" in sys.argv), indent=1))
