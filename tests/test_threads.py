"""Thread defaults of CPU training (fine2coarse.threads)."""

import os
import subprocess
import sys

import pytest

from fine2coarse.threads import busy_cores, choose_threads, omp_num_threads


@pytest.fixture(autouse=True)
def _no_omp_num_threads(monkeypatch):
    """Tests below the OMP_NUM_THREADS ones decide from cores and load: the variable the suite runs with is unset."""
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)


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


def test_auto_takes_omp_num_threads_when_it_is_a_positive_integer(monkeypatch):
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    assert choose_threads(0, cores=2, busy=0.0, passive=True) == (1, "")  # would be 2 without it
    monkeypatch.setenv("OMP_NUM_THREADS", " 3 ")
    assert choose_threads(0, cores=2, busy=1.9, passive=False) == (3, "")  # would be 1 without it
    monkeypatch.setenv("OMP_NUM_THREADS", "2,1")  # one count per nesting level: the outer one
    assert choose_threads(0, cores=8, busy=7.0, passive=False) == (2, "")


def test_requested_threads_win_over_omp_num_threads(monkeypatch):
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    assert choose_threads(4, cores=2, busy=0.0) == (4, "")


@pytest.mark.parametrize("raw", ["0", "-2", "two", "1.5"])
def test_a_malformed_omp_num_threads_is_ignored_with_a_note(monkeypatch, raw):
    monkeypatch.setenv("OMP_NUM_THREADS", raw)
    n, note = choose_threads(0, cores=2, busy=0.1, passive=False)
    assert n == 2 and f"OMP_NUM_THREADS={raw!r}" in note and "ignored" in note
    assert omp_num_threads()[0] is None


def test_an_empty_omp_num_threads_counts_as_unset(monkeypatch):
    monkeypatch.setenv("OMP_NUM_THREADS", "")
    assert omp_num_threads() == (None, "")
    assert choose_threads(0, cores=2, busy=1.2, passive=False)[0] == 1


def test_train_takes_omp_num_threads():
    """A CPU training's thread setting (train._set_threads, threads = 0) in a fresh process with OMP_NUM_THREADS=1
    leaves torch on one thread (every core was taken before, on a machine of two or more cores)."""
    code = ("import torch; from fine2coarse.config import Config; from fine2coarse.train import _set_threads; "
            "_set_threads(Config(threads=0), torch.device('cpu'), say=False); print(torch.get_num_threads())")
    for n in ("1", "2"):
        env = {**os.environ, "OMP_NUM_THREADS": n, "OMP_WAIT_POLICY": "PASSIVE"}
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
        assert out.stdout.split() == [n]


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
