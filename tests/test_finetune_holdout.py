"""Keep-best fine-tuning (`train --init CKPT`): a seeded share of the training shapes is held out and not trained on,
the start and the checks are scored on it, the best of them (the start included) is the run's checkpoint, and a
resumed run goes on with the same bookkeeping. End to end on the bundled real tables with the shipped table network,
a few steps each."""

import json
from pathlib import Path

import pytest
import torch

from fine2coarse import train as train_mod
from fine2coarse.checkpoints import load_model
from fine2coarse.cli import main
from fine2coarse.config import resolve
from fine2coarse.data.dataset import ShapeDataset
from fine2coarse.train import holdout_records, read_log, train, with_architecture_of

SAMPLES = Path(__file__).resolve().parents[1] / "data_samples"
DATA, INIT = SAMPLES / "real", SAMPLES / "checkpoints" / "table.pt"
pytestmark = pytest.mark.skipif(not (DATA / "manifest.csv").is_file() or not INIT.is_file(),
                                reason="needs data_samples/real and data_samples/checkpoints/table.pt")


def finetune_cfg(**over):
    """The README's recipe, shortened: Gamma held at kappa_min, a few steps (4 per epoch on the 13 tables trained)."""
    cfg = with_architecture_of(resolve("cpu"), INIT)
    return cfg.replace(**{"schedule": "constant", "steps": 12, "warmup_steps": 2, "threads": 1, **over})


def run(out, cfg=None, **kw):
    kw.setdefault("check_every", 4)
    kw.setdefault("holdout", 0.2)  # the command's default; the library's is off
    return train(cfg or finetune_cfg(), out, data=DATA, category="table", init=INIT, progress=False, **kw)


def weights(path) -> dict:
    return load_model(path)[0].state_dict()


def same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def test_holdout_records_is_seeded_per_category_and_leaves_one_to_train():
    rows = [{"status": "ok", "category": c, "source": f"{c}/{i}.obj"} for c, n in (("a", 16), ("b", 2), ("c", 1))
            for i in range(n)]
    held = holdout_records(rows, 0.2, 0)
    by_cat = {c: [r["source"] for r in held if r["category"] == c] for c in "abc"}
    assert [len(by_cat[c]) for c in "abc"] == [3, 1, 0]  # round(16 * 0.2); at least 1; none of a lone shape
    assert held == holdout_records(list(reversed(rows)), 0.2, 0)  # the order of the manifest does not matter
    assert any(holdout_records(rows, 0.2, s) != held for s in (1, 2, 3))  # the seed does
    assert len([r for r in holdout_records(rows, 0.9, 0) if r["category"] == "b"]) == 1  # one stays to train
    assert holdout_records(rows, 0.0, 0) == []
    for bad in (1.0, -0.1):
        with pytest.raises(ValueError, match="holdout"):
            holdout_records(rows, bad, 0)


def test_held_out_shapes_are_not_trained_on(tmp_path, monkeypatch):
    seen = set()
    real = ShapeDataset.arrays

    def arrays(self, index):
        seen.add(self.records[index]["source"])
        return real(self, index)

    monkeypatch.setattr(ShapeDataset, "arrays", arrays)
    run(tmp_path / "run", finetune_cfg(steps=4))
    held = set(json.loads((tmp_path / "run" / "holdout.json").read_text())["shapes"])
    train_sources = {r["source"] for r in ShapeDataset(DATA, category="table").records}
    assert len(held) == 3 and held <= train_sources
    assert seen == train_sources - held  # every other training shape, and no held-out one
    assert load_model(tmp_path / "run" / "checkpoint.pt")[2]["num_train_shapes"] == len(train_sources) - 3


def test_the_start_is_kept_when_finetuning_only_makes_the_holdout_worse(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "--init", str(INIT), "--data", str(DATA), "--category", "table", "--out", str(out),
                 "--set", "schedule=constant", "steps=8", "warmup_steps=1", "threads=1", "lr=0.01",  # 10x too fast
                 "--check-every", "4", "--no-progress"]) == 0
    said = capsys.readouterr().out
    assert "kept the start" in said and "held out 3 of 16 training shapes" in said
    ho = json.loads((out / "holdout.json").read_text())
    assert [c["step"] for c in ho["checks"]] == [0, 4, 8] and ho["kept"]["step"] == 0
    assert all(c["iou"] < ho["checks"][0]["iou"] for c in ho["checks"][1:])
    # the run's checkpoint is the start (the shipped weights), the last step went to last.pt
    assert same(weights(out / "checkpoint.pt"), weights(INIT))
    assert not same(weights(out / "last.pt"), weights(INIT))
    assert not (out / "best.pt").exists()
    meta = load_model(out / "checkpoint.pt")[2]
    assert meta["holdout"]["kept"] == {"step": 0, "iou": ho["checks"][0]["iou"]} and meta["epoch"] == 2
    log = read_log(out)
    assert log[-1]["kept_step"] == 0 and log[-1]["holdout_iou"] == ho["checks"][-1]["iou"]
    # --overwrite without keep-best leaves none of its files behind
    assert main(["train", "--init", str(INIT), "--data", str(DATA), "--category", "table", "--out", str(out),
                 "--overwrite", "--holdout", "0", "--set", "schedule=constant", "steps=4", "threads=1",
                 "--no-progress"]) == 0
    assert not any((out / n).exists() for n in ("holdout.json", "last.pt", "best.pt"))


def test_a_better_step_is_kept_with_its_own_weights(tmp_path, monkeypatch):
    scores = iter([0.40, 0.50, 0.60, 0.55])  # start, steps 4, 8, 12: step 8 is the best
    monkeypatch.setattr(train_mod, "holdout_score", lambda *a, **k: next(scores))
    at_epoch = {}
    run(tmp_path / "run", on_epoch_end=lambda e, model, r: at_epoch.update({e: train_mod._state_copy(model)}))
    out = tmp_path / "run"
    ho = json.loads((out / "holdout.json").read_text())
    assert [c["step"] for c in ho["checks"]] == [0, 4, 8, 12] and ho["kept"] == {"step": 8, "iou": 0.60}
    assert same(weights(out / "checkpoint.pt"), at_epoch[1])  # step 8 = the end of epoch 1
    assert same(weights(out / "last.pt"), at_epoch[2])
    assert train_mod.keep_best_line(train_mod.HoldOut.from_meta(ho), 12).startswith("kept step 8 of 12")


def test_real_finetuning_keeps_a_step_that_beats_the_start(tmp_path):
    run(tmp_path / "run")  # the recipe's learning rate: the hold-out IoU rises within 12 steps
    ho = json.loads((tmp_path / "run" / "holdout.json").read_text())
    assert ho["kept"]["step"] > 0 and ho["kept"]["iou"] > ho["checks"][0]["iou"]
    assert ho["kept"] == max(ho["checks"], key=lambda c: c["iou"])


def test_a_resumed_run_goes_on_with_its_holdout(tmp_path):
    run(tmp_path / "full")
    run(tmp_path / "part", stop_after=1)
    part = json.loads((tmp_path / "part" / "holdout.json").read_text())
    assert [c["step"] for c in part["checks"]] == [0, 4] and part["kept"] is None
    assert (tmp_path / "part" / "best.pt").is_file()
    with pytest.raises(ValueError, match="holdout 0.2, not 0.5"):
        run(tmp_path / "part", resume=True, holdout=0.5)
    run(tmp_path / "part", resume=True)
    full = json.loads((tmp_path / "full" / "holdout.json").read_text())
    assert json.loads((tmp_path / "part" / "holdout.json").read_text()) == full
    assert same(weights(tmp_path / "part" / "checkpoint.pt"), weights(tmp_path / "full" / "checkpoint.pt"))
    assert [r["loss"] for r in read_log(tmp_path / "part")] == [r["loss"] for r in read_log(tmp_path / "full")]
    # a finished run resumed does nothing more
    run(tmp_path / "part", resume=True)
    assert json.loads((tmp_path / "part" / "holdout.json").read_text()) == full


def test_holdout_zero_trains_on_every_shape_and_holdout_needs_init(tmp_path, capsys):
    assert main(["train", "--init", str(INIT), "--data", str(DATA), "--category", "table", "--out",
                 str(tmp_path / "all"), "--holdout", "0", "--set", "schedule=constant", "steps=4", "threads=1",
                 "--no-progress"]) == 0
    run(tmp_path / "lib", finetune_cfg(steps=4), holdout=None)  # the library's default
    for name in ("all", "lib"):
        assert not (tmp_path / name / "holdout.json").exists()
        meta = load_model(tmp_path / name / "checkpoint.pt")[2]
        assert meta["num_train_shapes"] == 16 and "holdout" not in meta
    capsys.readouterr()
    assert main(["train", "--data", str(DATA), "--category", "table", "--out", str(tmp_path / "scratch"),
                 "--holdout", "0.2", "--set", "steps=4", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--init" in err[0]
