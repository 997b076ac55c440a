"""How many torch CPU threads a training takes (config `threads`; 0 = decide here).

Two trainings on one 2-core machine, each with torch's default of one thread per core, ran 40-60x slower
than one (3 s per cpu-preset step instead of 0.05): four threads on two cores, and threads that wait for
each other at every operation (benchmarks/bench_threads.py measures it). So with threads = 0 a training
looks at how busy the machine is right now and takes only the cores that are free, at least one:

    threads = clamp(round(cores - busy), 1, cores)

cores: the CPUs this process may run on (os.sched_getaffinity); busy: the cores' utilisation by
everything else, measured from /proc/stat over 0.2 s (the 1-minute load average where /proc/stat is
missing). When that is fewer than the cores, `choose_threads` says so in a one-line note, which
`fine2coarse train` prints.

The larger effect is OpenMP's wait policy: with torch's default, threads that wait spin, and on a busy
machine two processes of 2 threads ran 9.8 and 13.4 s per step, one of 1 thread 0.55 s; with
OMP_WAIT_POLICY=PASSIVE the same pair ran 0.23 and 0.27 s (benchmarks/bench_threads.py, 2 cores, load ~11).
`import fine2coarse` sets PASSIVE unless the environment names a policy; the policy is read when torch
loads OpenMP, so it only takes effect when fine2coarse is imported before torch (`wait_policy_note`).
"""

from __future__ import annotations

import os
import time


def available_cores() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _cpu_times() -> tuple[float, float] | None:
    """(busy, total) jiffies of all CPUs from /proc/stat, or None."""
    try:
        with open("/proc/stat") as f:
            parts = [float(x) for x in f.readline().split()[1:]]
    except (OSError, ValueError):
        return None
    idle = parts[3] + (parts[4] if len(parts) > 4 else 0.0)  # idle + iowait
    return sum(parts) - idle, sum(parts)


def _own_times() -> float:
    t = os.times()
    return t.user + t.system


def busy_cores(interval: float = 0.2) -> float:
    """Cores in use by other processes, averaged over `interval` seconds (this process sleeps meanwhile)."""
    a, own_a = _cpu_times(), _own_times()
    if a is None:
        try:
            return max(0.0, os.getloadavg()[0] - 1.0)  # the load includes this process
        except OSError:  # pragma: no cover
            return 0.0
    t0 = time.perf_counter()
    time.sleep(interval)
    b, own_b = _cpu_times(), _own_times()
    wall = time.perf_counter() - t0
    total = b[1] - a[1]
    if total <= 0:
        return 0.0
    ncpu = os.cpu_count() or 1
    machine = (b[0] - a[0]) / total * ncpu  # busy cores of the whole machine
    return max(0.0, machine - (own_b - own_a) / max(wall, 1e-9))


def wait_policy_note() -> str:
    """'' when OpenMP's threads sleep while they wait (OMP_WAIT_POLICY=PASSIVE, which `import fine2coarse` sets
    unless torch was imported first or the user chose another policy), else one line saying what to do."""
    import fine2coarse

    policy = os.environ.get("OMP_WAIT_POLICY", "").upper()
    if policy == "PASSIVE" and not fine2coarse.TORCH_FIRST:
        return ""
    why = ("torch was imported before fine2coarse" if policy == "PASSIVE" else f"OMP_WAIT_POLICY={policy or 'unset'}")
    return (f"{why}: waiting OpenMP threads spin, and a second training or a busy notebook beside this one can slow "
            "both down tens of times; start Python with OMP_WAIT_POLICY=PASSIVE (or import fine2coarse first)")


def choose_threads(requested: int = 0, cores: int | None = None, busy: float | None = None) -> tuple[int, str]:
    """(threads, note): `requested` when > 0, else the free cores (at least 1). note is '' or one line."""
    if requested > 0:
        return int(requested), ""
    cores = available_cores() if cores is None else int(cores)
    busy = busy_cores() if busy is None else float(busy)
    threads = max(1, min(cores, int(round(cores - busy))))
    if threads < cores:
        return threads, (f"the machine is busy ({busy:.1f} of {cores} cores in use by other processes): "
                         f"training with {threads} thread(s); set threads=N to choose")
    return threads, ""
