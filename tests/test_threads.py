"""Thread defaults of CPU training (fine2coarse.threads)."""

import os
import subprocess
import sys

from fine2coarse.threads import busy_cores, choose_threads


def test_requested_threads_are_kept():
    assert choose_threads(3, cores=2, busy=5.0) == (3, "")


def test_auto_takes_the_free_cores_when_threads_spin_and_says_so_when_busy():
    assert choose_threads(0, cores=2, busy=0.1, passive=False) == (2, "")
    n, note = choose_threads(0, cores=2, busy=1.2, passive=False)
    assert n == 1 and "busy" in note and "1.2 of 2 cores" in note
    assert choose_threads(0, cores=2, busy=7.0, passive=False)[0] == 1  # never fewer than one
    assert choose_threads(0, cores=8, busy=2.6, passive=False)[0] == 5


def test_auto_keeps_every_core_when_waiting_threads_sleep():
    assert choose_threads(0, cores=2, busy=0.1, passive=True) == (2, "")
    n, note = choose_threads(0, cores=2, busy=1.5, passive=True)
    assert n == 2 and "busy" in note


def test_busy_cores_is_a_sane_number():
    b = busy_cores(0.05)
    assert 0.0 <= b <= (os.cpu_count() or 1) + 0.5


def test_import_sets_the_passive_wait_policy_unless_one_is_set():
    code = "import os, fine2coarse; print(os.environ['OMP_WAIT_POLICY'], fine2coarse.TORCH_FIRST)"
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["PASSIVE", "False"]
    out = subprocess.run([sys.executable, "-c", code], env={**env, "OMP_WAIT_POLICY": "ACTIVE"},
                         capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["ACTIVE", "False"]
    out = subprocess.run([sys.executable, "-c", "import torch; " + code], env=env, capture_output=True, text=True,
                         check=True)
    assert out.stdout.split() == ["PASSIVE", "True"]
