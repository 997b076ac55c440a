"""Training: schedule pieces, a smoke run that learns and follows Gamma(phi), resume, NaN stop, DDP (gloo)."""

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from synthetic_shapes import SyntheticTables

from fine2coarse import train as train_mod
from fine2coarse.config import preset
from fine2coarse.inference import load_model
from fine2coarse.train import LOSS_TERMS, TrainingDiverged, lr_factor, prune_decision, read_log, train

HERE = Path(__file__).parent


def tables(cfg, n=8):
    return SyntheticTables(n, cfg.num_points, cfg.num_volume_points)


def test_lr_warmup_then_cosine():
    assert lr_factor(0, 10, 100) == pytest.approx(0.1)
    assert lr_factor(9, 10, 100) == pytest.approx(1.0)
    assert lr_factor(10, 10, 100) == pytest.approx(1.0)
    assert lr_factor(55, 10, 100) == pytest.approx(0.5)
    assert lr_factor(100, 10, 100) == pytest.approx(0.0, abs=1e-12)
    assert lr_factor(0, 0, 10) == pytest.approx(1.0)


def test_prune_decision_threshold_and_never_below_kappa_min():
    g = torch.tensor([0.5, 0.001, 0.2, 0.005, 0.0])
    assert prune_decision(g, 0.01, 2).tolist() == [True, False, True, False, False]
    # only 2 over the threshold but kappa_min = 4: the 4 largest stay, ties to the lower position
    g2 = torch.tensor([0.5, 0.001, 0.2, 0.001, 0.0, 0.001])
    assert prune_decision(g2, 0.01, 4).tolist() == [True, True, True, True, False, False]
    assert prune_decision(torch.zeros(3), 0.01, 3).all()


def test_smoke_training_lowers_the_loss_and_follows_gamma(tmp_path):
    cfg = preset("smoke").replace(epochs=30, kappa_max=16, kappa_min=5, device="cpu")
    seen = []
    train(cfg, tmp_path, dataset=tables(cfg, 16), progress=False, on_epoch_end=lambda e, m, r: seen.append(e))
    log = read_log(tmp_path)
    assert [r["epoch"] for r in log] == list(range(30)) == seen
    for key in ("epoch", "phi", "target_count", "active_latents", "mean_cuboids", "lr", "seconds", *LOSS_TERMS):
        assert key in log[0], key
    assert log[-1]["L_surf"] < 0.7 * log[0]["L_surf"] and log[-1]["L_vol"] < 0.7 * log[0]["L_vol"]
    assert [r["target_count"] for r in log] == sorted((r["target_count"] for r in log), reverse=True)
    assert log[0]["target_count"] == 16 and log[-1]["target_count"] == 5
    assert abs(log[-1]["mean_cuboids"] - log[-1]["target_count"]) <= 1.5
    assert all(r["active_latents"] >= 5 for r in log)
    model, cfg2, meta = load_model(tmp_path / "checkpoint.pt")
    assert meta["epoch"] == 30 and cfg2 == cfg
    assert not list(tmp_path.glob("*.tmp*"))  # atomic writes leave nothing behind


def test_resume_gives_the_same_weights_as_an_uninterrupted_run(tmp_path):
    cfg = preset("smoke").replace(epochs=4, device="cpu")
    train(cfg, tmp_path / "full", dataset=tables(cfg), progress=False)
    train(cfg, tmp_path / "part", dataset=tables(cfg), progress=False, stop_after=2)
    assert torch.load(tmp_path / "part" / "checkpoint.pt", weights_only=True)["epoch"] == 2
    train(cfg, tmp_path / "part", dataset=tables(cfg), progress=False, resume=True)
    a = torch.load(tmp_path / "full" / "checkpoint.pt", weights_only=True)
    b = torch.load(tmp_path / "part" / "checkpoint.pt", weights_only=True)
    assert a["epoch"] == b["epoch"] == 4
    for k, v in a["model"].items():
        assert torch.equal(v, b["model"][k]), k
    la, lb = read_log(tmp_path / "full"), read_log(tmp_path / "part")
    assert [r["loss"] for r in la] == [r["loss"] for r in lb]
    with pytest.raises(ValueError, match="differs"):
        train(cfg.replace(lr=0.5), tmp_path / "part", dataset=tables(cfg), progress=False, resume=True)
    with pytest.raises(FileNotFoundError):
        train(cfg, tmp_path / "none", dataset=tables(cfg), progress=False, resume=True)


def test_nan_loss_stops_and_keeps_the_last_good_checkpoint(tmp_path, monkeypatch):
    cfg = preset("smoke").replace(epochs=4, device="cpu")
    ds = tables(cfg)
    real = train_mod.total_loss

    def poisoned(pred, xs, xv, cfg_, count, generators=None):
        out = real(pred, xs, xv, cfg_, count, generators)
        if ds.epoch == 2:
            out["loss"] = out["loss"] * float("nan")
        return out

    monkeypatch.setattr(train_mod, "total_loss", poisoned)
    with pytest.raises(TrainingDiverged, match="epoch 2"):
        train(cfg, tmp_path, dataset=ds, progress=False)
    model, _, meta = load_model(tmp_path / "checkpoint.pt")
    assert meta["epoch"] == 2
    assert all(torch.isfinite(p).all() for p in model.parameters())
    assert len(read_log(tmp_path)) == 2


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_ddp_two_cpu_processes_agree_with_one_process(tmp_path):
    cfg = preset("smoke").replace(epochs=2, device="cpu")
    train(cfg, tmp_path / "one", dataset=tables(cfg), progress=False)
    env = {**os.environ, "OMP_NUM_THREADS": "1", "F2C_DIST_BACKEND": "gloo"}
    for attempt in range(2):  # the free port can be taken by another process before torchrun binds it
        cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node=2", f"--master_port={_free_port()}",
               str(HERE / "ddp_worker.py"), str(tmp_path / "two"), "2"]
        res = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
        if res.returncode == 0 or "address already in use" not in res.stderr.lower():
            break
    assert res.returncode == 0, res.stderr[-3000:]
    a = torch.load(tmp_path / "one" / "checkpoint.pt", weights_only=True)
    b = torch.load(tmp_path / "two" / "checkpoint.pt", weights_only=True)
    assert b["meta"]["world_size"] == 2
    assert torch.equal(a["model"]["active"], b["model"]["active"])
    for k, v in a["model"].items():
        torch.testing.assert_close(b["model"][k], v, rtol=1e-4, atol=1e-5, msg=k)
    la, lb = read_log(tmp_path / "one"), read_log(tmp_path / "two")
    for ra, rb in zip(la, lb):
        assert ra["loss"] == pytest.approx(rb["loss"], rel=1e-4)
        assert ra["mean_cuboids"] == rb["mean_cuboids"]
    json.dumps(lb)  # the log is plain JSON


DATA = HERE.parent / "data_samples" / "shapes"


@pytest.mark.slow
@pytest.mark.skipif(not (DATA / "manifest.csv").is_file(), reason="needs the bundled data_samples/shapes")
def test_train_command_on_the_bundled_samples(tmp_path, capsys):
    from fine2coarse.cli import main
    from fine2coarse.snapshots import load_snapshots

    rc = main(["train", "--config", "smoke", "--data", str(DATA), "--out", str(tmp_path / "run"), "--category", "table",
               "--set", "epochs=2", "--device", "cpu", "--no-progress", "--snapshots", "2"])
    assert rc == 0
    assert "trained 2 epochs" in capsys.readouterr().out
    log = read_log(tmp_path / "run")
    assert len(log) == 2 and (tmp_path / "run" / "config.yaml").is_file()
    model, cfg, meta = load_model(tmp_path / "run" / "checkpoint.pt")
    assert meta["category"] == "table" and meta["num_train_shapes"] == 32
    # --snapshots 2: the first test table's cuboids (all latents active in that epoch) at epochs 0 and 1
    source, frames = load_snapshots(tmp_path / "run" / "snapshots.json")
    assert source.startswith("table") and [f[0] for f in frames] == [0, 1]
    assert [f[1] for f in frames] == [r["target_count"] for r in log]
    assert [len(f[2]) for f in frames] == [r["active_latents"] for r in log]
    # a resumed finished run does nothing more; a bad data folder is a clean error
    assert main(["train", "--config", "smoke", "--data", str(DATA), "--out", str(tmp_path / "run"), "--category",
                 "table", "--set", "epochs=2", "--resume", "--no-progress"]) == 0
    assert len(read_log(tmp_path / "run")) == 2
    assert len(load_snapshots(tmp_path / "run" / "snapshots.json")[1]) == 2
    assert main(["train", "--config", "smoke", "--data", str(tmp_path / "nowhere"), "--out", str(tmp_path / "r2")]) == 2
    assert "manifest.csv" in capsys.readouterr().err


def test_paper_preset_one_training_step_on_cpu():
    """The paper's configuration unchanged (but a batch of 2) runs a full step on the CPU."""
    from fine2coarse.losses import total_loss
    from fine2coarse.model import build_model

    cfg = preset("paper")
    model = build_model(cfg).train()
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr)
    x = torch.rand(2, cfg.num_points, 3) - 0.5
    terms = total_loss(model(x), x, x, cfg, count=cfg.kappa_max)
    opt.zero_grad()
    terms["loss"].backward()
    opt.step()
    assert torch.isfinite(terms["loss"]) and model.latents.grad.abs().sum() > 0


def test_snapshot_recorder_keeps_earlier_snapshots_when_resumed(tmp_path):
    from fine2coarse.snapshots import SnapshotRecorder, load_snapshots, snapshot_epochs

    assert snapshot_epochs(500, 7) == {0, 83, 166, 250, 333, 416, 499}
    assert snapshot_epochs(10, 1) == {9} and snapshot_epochs(3, 5) == {0, 1, 2}
    with pytest.raises(ValueError, match="count"):
        snapshot_epochs(10, 0)
    cfg = preset("smoke").replace(epochs=4, device="cpu")
    ds = tables(cfg)
    points = ds[0]["surface_points"].numpy()
    path = tmp_path / "run" / "snapshots.json"
    rec = SnapshotRecorder(path, points, "table_x", snapshot_epochs(cfg.epochs, 3))  # epochs 0, 2, 3
    train(cfg, tmp_path / "run", dataset=ds, progress=False, stop_after=3, on_epoch_end=rec)
    assert [f[0] for f in load_snapshots(path)[1]] == [0, 2]
    rec = SnapshotRecorder(path, points, "table_x", snapshot_epochs(cfg.epochs, 3), resume=True)  # a new process
    train(cfg, tmp_path / "run", dataset=ds, progress=False, resume=True, on_epoch_end=rec)
    source, frames = load_snapshots(path)
    assert source == "table_x" and [f[0] for f in frames] == [0, 2, 3]
    log = read_log(tmp_path / "run")
    assert [f[1] for f in frames] == [log[e]["target_count"] for e in (0, 2, 3)]
    assert SnapshotRecorder(path, points, "table_x", {0}).items == []  # a fresh run starts empty
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        SnapshotRecorder(path, points[:, :2], "x", {0})
