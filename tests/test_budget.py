"""The step budget (config `steps`): collections of any size train for about the same number of steps."""

import json

import pytest
from synthetic_shapes import SyntheticTables

from fine2coarse.config import preset
from fine2coarse.train import describe_budget, plan_budget, read_log, train


def test_step_budget_gives_the_same_steps_for_any_collection_size():
    cfg = preset("cpu")  # steps 4000, batch 4
    for n in (32, 51, 500):
        b = plan_budget(cfg, n)
        assert b.steps_per_epoch == -(-n // 4)
        assert abs(b.total_steps - 4000) <= b.steps_per_epoch / 2
        assert b.total_steps == b.epochs * b.steps_per_epoch and b.warmup_steps == 40
    # the 32 training shapes of data_samples: exactly 500 epochs of 8 steps
    assert plan_budget(cfg, 32)[:4] == (500, 8, 4000, 40)
    # the shipped checkpoints' recipe (scripts/make_checkpoints.py): 10000 steps on the 512 shapes of the variety
    # corpus are 78 epochs of 128 steps, the 9984 steps their meta records
    assert plan_budget(cfg.replace(steps=10000), 512)[:3] == (78, 128, 9984)
    # more steps than one epoch of a huge collection: still one epoch
    assert plan_budget(cfg.replace(steps=3), 100).epochs == 1


def test_epoch_budget_is_the_paper_and_naming_epochs_switches_to_it():
    paper = preset("paper")
    assert paper.steps == 0
    b = plan_budget(paper, 160)
    assert b == (1000, 10, 10000, 50, 160)
    cpu = preset("cpu").override(["epochs=7"])
    assert cpu.steps == 0 and plan_budget(cpu, 32).epochs == 7
    both = preset("cpu").override(["epochs=7", "steps=100"])
    assert both.steps == 100 and plan_budget(both, 32).epochs == 12  # round(100 / 8)


def test_describe_budget_names_steps_epochs_and_minutes():
    b = plan_budget(preset("cpu"), 51)
    text = describe_budget(b, 0.075)
    assert "4004 steps = 308 epochs x 13 steps (51 training shapes)" in text and "5.0 min" in text


def test_training_with_a_step_budget_runs_those_steps(tmp_path):
    cfg = preset("smoke").replace(steps=12, warmup_steps=2, batch_size=4, device="cpu")
    ds = SyntheticTables(8, cfg.num_points, cfg.num_volume_points)  # 2 steps per epoch
    train(cfg, tmp_path, dataset=ds, progress=True)
    log = read_log(tmp_path)
    assert [r["epoch"] for r in log] == list(range(6))
    assert [r["phi"] for r in log] == pytest.approx([e / 6 for e in range(6)])
    assert log[0]["target_count"] == cfg.kappa_max and log[-1]["target_count"] >= cfg.kappa_min
    plan = json.loads((tmp_path / "budget.json").read_text())
    assert plan["total_steps"] == 12 and plan["epochs"] == 6 and plan["step_seconds_estimate"] > 0


def test_init_starts_from_a_checkpoint_and_refuses_another_architecture(tmp_path):
    import torch

    from fine2coarse.checkpoints import load_model

    cfg = preset("smoke").replace(epochs=2, device="cpu")
    ds = SyntheticTables(8, cfg.num_points, cfg.num_volume_points)
    train(cfg, tmp_path / "a", dataset=ds, progress=False)
    src, _, _ = load_model(tmp_path / "a" / "checkpoint.pt")
    # lr 0: the fine-tuned network is exactly the one it started from (weights, and the pruning mask but for any
    # latents train.reduce_latents dropped; at the checkpoint's own kappa_min, as here, it drops none)
    train(cfg.replace(lr=0.0, schedule="constant"), tmp_path / "b", dataset=ds, progress=False,
          init=tmp_path / "a" / "checkpoint.pt")
    got, _, meta = load_model(tmp_path / "b" / "checkpoint.pt")
    a, b = src.state_dict(), got.state_dict()
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a if k != "active")
    expected = a["active"].clone()
    expected[meta.get("dropped_latents", [])] = False
    assert torch.equal(b["active"], expected) and int(expected.sum()) >= cfg.kappa_min
    assert meta["init"].endswith("checkpoint.pt")
    # held at kappa_min (schedule=constant), the fine-tuned network is still the fine-to-coarse one it started as,
    # and a fine-tune of that one too; a run from scratch is what its schedule says
    from fine2coarse.checkpoints import FIXED_COUNT, checkpoint_info, find_fixed_count

    assert meta["network_schedule"] == cfg.schedule != FIXED_COUNT
    assert checkpoint_info(tmp_path / "b" / "checkpoint.pt").schedule == cfg.schedule
    train(cfg.replace(lr=0.0, schedule="constant", epochs=1), tmp_path / "b2", dataset=ds, progress=False,
          init=tmp_path / "b" / "checkpoint.pt")
    assert checkpoint_info(tmp_path / "b2" / "checkpoint.pt").schedule == cfg.schedule
    assert find_fixed_count(tmp_path / "a" / "checkpoint.pt") is None  # b and b2 are no fixed-count baselines
    train(cfg.replace(schedule="constant", epochs=1), tmp_path / "fixed", dataset=ds, progress=False)
    assert checkpoint_info(tmp_path / "fixed" / "checkpoint.pt").schedule == FIXED_COUNT
    assert find_fixed_count(tmp_path / "a" / "checkpoint.pt") == tmp_path / "fixed" / "checkpoint.pt"
    with pytest.raises(ValueError, match="width=32 \\(here 48\\)"):
        train(cfg.replace(width=48), tmp_path / "c", dataset=ds, progress=False, init=tmp_path / "a" / "checkpoint.pt")


def test_init_takes_the_architecture_of_its_checkpoint(tmp_path, capsys):
    """`train --init CKPT` builds the network CKPT holds (kappa_max 6 here, the preset says 12); a key the user
    sets stays theirs, and a mismatch is the clear refusal of initialize_from; a missing CKPT is named."""
    from common import write_prepared

    from fine2coarse.checkpoints import read_checkpoint
    from fine2coarse.cli import main
    from fine2coarse.train import with_architecture_of

    cfg = preset("smoke").replace(epochs=1, kappa_max=6, width=48, device="cpu")
    train(cfg, tmp_path / "a", dataset=SyntheticTables(4, cfg.num_points, cfg.num_volume_points), progress=False)
    ckpt = tmp_path / "a" / "checkpoint.pt"
    smoke = preset("smoke")
    got = with_architecture_of(smoke, ckpt)
    assert (got.kappa_max, got.width, got.lr) == (6, 48, smoke.lr)  # architecture from the file, the rest kept
    assert with_architecture_of(smoke, ckpt, ["kappa_max=12"]).kappa_max == smoke.kappa_max == 12
    data = write_prepared(tmp_path / "data", n_train=4, n_test=1)
    args = ["train", "--config", "smoke", "--data", str(data), "--device", "cpu", "--no-progress", "--init", str(ckpt)]
    assert main([*args, "--out", str(tmp_path / "b"), "--set", "epochs=1"]) == 0
    b = read_checkpoint(tmp_path / "b" / "checkpoint.pt")["config"]
    assert (b["kappa_max"], b["width"]) == (6, 48)
    capsys.readouterr()
    assert main([*args, "--out", str(tmp_path / "c"), "--set", "epochs=1", "kappa_max=12"]) == 2
    assert "kappa_max=6 (here 12)" in capsys.readouterr().err
    missing = tmp_path / "none.pt"
    assert main([*args[:-1], str(missing), "--out", str(tmp_path / "d"), "--set", "epochs=1"]) == 2
    assert f"{missing}: no such checkpoint" in capsys.readouterr().err


def test_fine_tuning_below_the_checkpoints_count_drops_the_latent_missed_least(tmp_path):
    """`train --init CKPT --set kappa_min=K` with K below the kappa_min CKPT was trained to first drops latents itself
    (train.reduce_latents): each time the one whose removal leaves the lowest L_rec on the training shapes,
    checked against L_rec computed for every candidate; the run then starts with K latents."""
    import torch

    from fine2coarse.checkpoints import load_model, read_checkpoint
    from fine2coarse.losses import total_loss
    from fine2coarse.train import mix_seed, reduce_latents

    cfg = preset("smoke").replace(epochs=1, kappa_max=6, kappa_min=6, schedule="constant", device="cpu")
    ds = SyntheticTables(4, cfg.num_points, cfg.num_volume_points)
    train(cfg, tmp_path / "a", dataset=ds, progress=False)
    ckpt = tmp_path / "a" / "checkpoint.pt"
    model, _, _ = load_model(ckpt)
    assert int(model.active.sum()) == 6
    xs = torch.stack([ds[i]["surface_points"] for i in range(len(ds))]).float()
    xv = torch.stack([ds[i]["volume_points"] for i in range(len(ds))]).float()

    def rec_without(m) -> float:  # L_rec of the whole collection in one batch, latent m switched off
        model.active[m] = False
        gens = [torch.Generator().manual_seed(mix_seed(cfg.seed, i)) for i in range(len(ds))]
        start = torch.stack([torch.randint(xs.shape[1], (1,), generator=g) for g in gens]).view(-1)
        with torch.no_grad():
            t = total_loss(model.eval()(xs, start=start), xs, xv, cfg, 4, generators=gens)
        model.active[m] = True
        return float(cfg.lambda_surf * t["L_surf"] + cfg.lambda_vol * t["L_vol"])

    losses = {m: rec_without(m) for m in model.active_index().tolist()}
    dropped = reduce_latents(model, cfg.replace(batch_size=len(ds)), ds, 4, torch.device("cpu"))
    assert len(dropped) == 2 and int(model.active.sum()) == 4
    assert dropped[0] == min(losses, key=losses.get)
    assert not model.active[dropped].any()

    train(cfg.replace(kappa_min=4), tmp_path / "b", dataset=ds, progress=False, init=ckpt)
    b = read_checkpoint(tmp_path / "b" / "checkpoint.pt")
    assert b["meta"]["dropped_latents"][0] == dropped[0]
    assert read_log(tmp_path / "b")[0]["active_latents"] <= 4
