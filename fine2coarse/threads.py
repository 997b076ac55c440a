"""How many torch CPU threads a training takes (config `threads`; 0 = decide here).

Two trainings on one 2-core machine, each with torch's default of one thread per core, ran 40-60x slower
than one (3 s per cpu-preset step instead of 0.05): four threads on two cores, and threads that wait for
each other at every operation (benchmarks/bench_threads.py measures it). So with threads = 0 a training
looks at how busy the machine is right now and takes only the cores that are free, at least one:

    threads = cores                                  when waiting threads sleep (OMP_WAIT_POLICY=PASSIVE)
    threads = clamp(round(cores - busy), 1, cores)   when they spin (torch imported first, or ACTIVE)

cores: the CPUs this process may run on (os.sched_getaffinity); busy: the cores' utilisation by
everything else, measured from /proc/stat over 0.2 s (the 1-minute load average where /proc/stat is
missing). On a busy machine `choose_threads` says so in a one-line note, which `fine2coarse train` prints.
With threads = 0 and OMP_NUM_THREADS set to a positive integer N, a training takes N threads (the user's choice,
as torch itself would read it) and measures nothing.
The first decision holds for the rest of the process, so two trainings in one process (a run and its
resumed continuation, a notebook's runs) use the same thread count and stay bit-for-bit comparable.

The larger effect is OpenMP's wait policy (benchmarks/bench_threads.py; docs/results.md#threads).
So with PASSIVE a training keeps every core (fewer threads were slower here), and without it (spinning
waits) it takes only the free ones: 2 spinning threads on a busy machine were 10-15x slower than one.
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


def omp_num_threads() -> tuple[int | None, str]:
    """(N, '') when OMP_NUM_THREADS is a positive integer N; (None, '') when unset or empty; (None, note) else."""
    raw = os.environ.get("OMP_NUM_THREADS", "").strip()
    if not raw:
        return None, ""
    try:
        n = int(raw.split(",")[0])  # OpenMP allows a list (one count per nesting level): the outer level
    except ValueError:
        n = 0
    if n > 0:
        return n, ""
    return None, f"OMP_NUM_THREADS={raw!r} is not a positive integer: ignored, threads chosen from the machine"


_DECIDED: int | None = None  # the first measured decision of this process


def choose_threads(requested: int = 0, cores: int | None = None, busy: float | None = None,
                   passive: bool | None = None) -> tuple[int, str]:
    """(threads, note): `requested` when > 0; else every core when waiting threads sleep (passive, the
    default after `import fine2coarse`), and only the free cores (at least 1) when they spin; with
    `requested` 0 and OMP_NUM_THREADS a positive integer, that number (a malformed value is ignored with a note).
    note is '' or one line, when the machine is busy or OMP_NUM_THREADS cannot be read."""
    if requested > 0:
        return int(requested), ""
    env, env_note = omp_num_threads()
    if env is not None:
        return env, ""
    threads, note = _auto_threads(cores, busy, passive)
    return threads, "; ".join(x for x in (env_note, note) if x)


def _auto_threads(cores: int | None, busy: float | None, passive: bool | None) -> tuple[int, str]:
    """choose_threads with threads = 0 and no OMP_NUM_THREADS: from the cores, their load and the wait policy."""
    global _DECIDED
    measured = cores is None and busy is None and passive is None
    if measured and _DECIDED is not None:
        return _DECIDED, ""  # one decision per process: runs in one process stay bit-for-bit comparable
    cores = available_cores() if cores is None else int(cores)
    busy = busy_cores() if busy is None else float(busy)
    passive = (wait_policy_note() == "") if passive is None else passive
    free = max(1, min(cores, int(round(cores - busy))))
    threads = cores if (passive or free >= cores) else free
    if measured:
        _DECIDED = threads
    if free >= cores:
        return cores, ""
    if passive:
        return cores, (f"the machine is busy ({busy:.1f} of {cores} cores in use by other processes): "
                       "steps will be slower than the estimate of an idle machine")
    return free, (f"the machine is busy ({busy:.1f} of {cores} cores in use by other processes) and waiting "
                  f"threads spin: training with {free} thread(s); set threads=N to choose")
