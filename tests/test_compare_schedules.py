"""scripts/compare_schedules.py: both shipped networks fine-tuned per seed and scored together; the spread over the
seeds; a rerun that trains nothing; runs of other settings refused."""

import importlib.util
import json
import statistics
from pathlib import Path

import pytest

from fine2coarse.checkpoints import read_checkpoint

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "data_samples" / "shapes"


def _script():
    spec = importlib.util.spec_from_file_location("compare_schedules", ROOT / "scripts" / "compare_schedules.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_spread_is_the_mean_and_sample_sd_of_the_seed_rows():
    cs = _script()
    rows = [{m: {"num": 5.0 + i, "cd": 0.01 * (i + 1), "iou": iou} for m, iou in zip(cs.METHODS, ious)}
            for i, ious in enumerate([(0.5, 0.4, 0.3), (0.6, 0.7, 0.2), (0.7, 0.5, 0.1)])]
    sp = cs.spread(rows)
    assert sp["f2c"]["iou"]["mean"] == pytest.approx(0.6)
    assert sp["f2c"]["iou"]["sd"] == pytest.approx(0.1)  # sample sd of 0.5, 0.6, 0.7
    assert sp["fixed_count"]["num"]["mean"] == pytest.approx(6.0)
    d = sp["iou_f2c_minus_fixed"]
    assert d["mean"] == pytest.approx(statistics.fmean([0.1, -0.1, 0.2]))
    assert d["sd"] == pytest.approx(statistics.stdev([0.1, -0.1, 0.2]))
    assert (d["f2c_ahead"], d["seeds"]) == (2, 3)
    assert cs.spread(rows[:1])["f2c"]["iou"]["sd"] == 0.0


@pytest.mark.slow
def test_two_seeds_fine_tune_both_networks_and_a_rerun_trains_nothing(tmp_path, capsys):
    import shutil

    cs = _script()
    out, mine = tmp_path / "cmp", tmp_path / "ck"
    mine.mkdir()
    for name in ("table.pt", "table_fixed_count.pt"):
        shutil.copyfile(ROOT / "data_samples" / "checkpoints" / name, mine / name)
    args = ["--data", str(DATA), "--category", "table", "--out", str(out), "--checkpoints", str(mine), "--seeds", "0",
            "1", "--steps", "2", "--no-progress"]
    assert cs.main(args) == 0
    said = capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())["table"]
    assert set(summary["seeds"]) == {"0", "1"} and summary["steps"] == 2
    for s in (0, 1):
        for name, suffix in cs.NETWORKS.items():
            ck = read_checkpoint(out / "table" / f"{name}_s{s}" / "checkpoint.pt")
            assert ck["config"]["seed"] == s and ck["config"]["schedule"] == "constant"
            assert ck["meta"]["init"] == str(mine / f"table{suffix}.pt")
        row = summary["seeds"][str(s)]
        assert all(0.0 < row[m]["iou"] <= 1.0 and row[m]["num"] >= 1 for m in cs.METHODS)
        # k-means gets as many boxes as fine-to-coarse kept
        assert row["kmeans_obb_same_num"]["num"] == pytest.approx(row["f2c"]["num"])
    # the two seeds are different runs, and the spread is taken over them
    assert summary["seeds"]["0"]["f2c"] != summary["seeds"]["1"]["f2c"]
    ious = [summary["seeds"][s]["f2c"]["iou"] for s in ("0", "1")]
    assert summary["spread"]["f2c"]["iou"]["mean"] == pytest.approx(statistics.fmean(ious))
    assert "f2c ahead in" in said and "shipped" in said
    # the shipped row does not depend on the fine-tunes: it is the shipped pair's own score
    from fine2coarse.evaluate import evaluate

    table, _ = evaluate([ROOT / "data_samples" / "checkpoints" / "table.pt"], DATA, categories=["table"],
                        fixed_count=[ROOT / "data_samples" / "checkpoints" / "table_fixed_count.pt"], progress=False)
    assert summary["shipped"]["f2c"]["iou"] == pytest.approx(table["table"]["f2c"]["iou"])
    # a rerun finds every run done and every shape scored
    stamp = (out / "table" / "f2c_s0" / "checkpoint.pt").stat().st_mtime_ns
    assert cs.main(args) == 0
    assert (out / "table" / "f2c_s0" / "checkpoint.pt").stat().st_mtime_ns == stamp
    assert json.loads((out / "summary.json").read_text())["table"]["seeds"] == summary["seeds"]
    capsys.readouterr()
    # other settings in the same folder are refused with the folder named, not mixed in
    assert cs.main(args[:-2] + ["3", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "other settings" in err and str(out / "table") in err
    # so is a checkpoint replaced under the same name (retrained): a rerun never reuses fine-tunes of the old one
    shutil.copyfile(mine / "table.pt", mine / "table_fixed_count.pt")
    assert cs.main(args) == 2
    assert "other settings" in capsys.readouterr().err


@pytest.mark.slow
def test_from_scratch_trains_both_schedules_without_a_checkpoint_and_records_a_diverged_seed(tmp_path, capsys,
                                                                                             monkeypatch):
    cs = _script()
    out = tmp_path / "cmp"
    args = ["--data", str(DATA), "--category", "table", "--out", str(out), "--checkpoints", str(tmp_path / "none"),
            "--from-scratch", "--seeds", "0", "1", "--steps", "2", "--no-progress", "--picture"]
    real_train = cs.train

    def train(cfg, run, **kw):  # seed 1 of the fixed-count run diverges, as the paper's failed runs do
        if cfg.seed == 1 and cfg.schedule == "constant":
            raise cs.TrainingDiverged("loss became nan at step 2")
        return real_train(cfg, run, **kw)

    monkeypatch.setattr(cs, "train", train)
    assert cs.main(args) == 0  # no checkpoint folder is needed
    said = capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())["table"]
    assert summary["from_scratch"] and summary["steps"] == 2 and "shipped" not in summary
    for name, schedule in (("f2c", "half-cos"), ("fixed_count", "constant")):
        ck = read_checkpoint(out / "table" / f"{name}_s0" / "checkpoint.pt")
        assert ck["meta"]["init"] is None and ck["config"]["schedule"] == schedule and ck["config"]["seed"] == 0
        assert ck["config"]["steps"] == 2
    assert summary["seeds"]["1"] == {"diverged": ["fixed_count"]}
    assert "seed 1     diverged: fixed_count" in said and "shipped" not in said
    # the spread is taken over the scored seed only
    row = summary["seeds"]["0"]
    assert summary["spread"]["f2c"]["iou"]["mean"] == pytest.approx(row["f2c"]["iou"])
    assert summary["spread"]["iou_f2c_minus_fixed"]["seeds"] == 1
    # the fit along each run, read from its log: the fixed count holds kappa_min (7 for tables) from the start
    assert [p["at"] for p in row["fit"]["f2c"]] == list(cs.FIT_AT)
    assert all(p["count"] == 7 and p["rec"] > 0 for p in row["fit"]["fixed_count"])
    assert summary["spread"]["fit"]["f2c"][-1]["rec"] == pytest.approx(row["fit"]["f2c"][-1]["rec"])
    assert "fit of the training shapes" in said
    # the picture: the 8 first test shapes (columns of 220 px) above the two networks of the one scored seed
    from PIL import Image

    from fine2coarse.data.dataset import PreparedDataset

    n_test = len(PreparedDataset(DATA).records("test", "table"))
    with Image.open(out / "table" / "seeds.png") as im:
        assert im.size == (220 * min(8, n_test), 240 * 3)
    # fine-tunes are other settings: refused in the same folder, not mixed with the runs from scratch
    fine = [a for a in args if a not in ("--from-scratch", "--picture")]
    fine[fine.index("--checkpoints") + 1] = str(ROOT / "data_samples" / "checkpoints")
    assert cs.main(fine) == 2
    assert "other settings" in capsys.readouterr().err


def test_from_scratch_with_every_run_diverged_reports_it_and_draws_nothing(tmp_path, capsys, monkeypatch):
    cs = _script()

    def train(cfg, run, **kw):
        raise cs.TrainingDiverged("loss became nan at step 1")

    monkeypatch.setattr(cs, "train", train)
    out = tmp_path / "cmp"
    args = ["--data", str(DATA), "--category", "table", "--out", str(out), "--from-scratch", "--seeds", "0",
            "--steps", "2", "--no-progress", "--picture"]
    assert cs.main(args) == 2
    captured = capsys.readouterr()
    assert "seed 0     diverged: f2c, fixed_count" in captured.out and "no seed was scored" in captured.out
    assert "table: no scored seed to draw" in captured.err and not (out / "table" / "seeds.png").exists()
    summary = json.loads((out / "summary.json").read_text())["table"]
    assert summary["seeds"] == {"0": {"diverged": ["f2c", "fixed_count"]}} and summary["spread"] is None


@pytest.mark.slow
def test_folds_score_every_shape_once_by_networks_that_never_trained_on_it(tmp_path, capsys):
    from fine2coarse.data.dataset import PreparedDataset
    from fine2coarse.files import read_jsonl
    from tests.common import write_prepared

    cs = _script()
    data = write_prepared(tmp_path / "ds", n_train=4, n_test=2)  # 6 tables
    every = {r["source"] for r in PreparedDataset(data).records()}
    out = tmp_path / "cmp"
    args = ["--data", str(data), "--category", "table", "--out", str(out), "--folds", "3", "--seeds", "0",
            "--steps", "2", "--no-progress"]
    assert cs.main(args) == 0
    said = capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())["table"]
    assert summary["folds"] == 3 and set(summary["seeds"]) == {"f0s0", "f1s0", "f2s0"}
    tested, ious = [], []
    for k in range(3):
        row = summary["seeds"][f"f{k}s0"]
        view = PreparedDataset(row["data"])
        rows = [r for r in read_jsonl(out / "table" / f"f{k}s0.per_shape.jsonl") if "source" in r]
        scored = {r["source"] for r in rows}
        ious += [r["methods"]["f2c"]["iou"] for r in rows]
        assert scored == {r["source"] for r in view.records("test")}
        assert not scored & {r["source"] for r in view.records("train")}
        ck = read_checkpoint(Path(row["runs"]["f2c"]) / "checkpoint.pt")
        assert ck["meta"]["num_train_shapes"] == len(view.records("train")) == 6 - len(scored)
        tested.append(scored)
    assert set().union(*tested) == every and sum(map(len, tested)) == len(every)
    # the cross-validated score is the mean over every shape, each scored by its fold; the spread is over seeds
    assert summary["pooled"]["0"]["f2c"]["iou"] == pytest.approx(statistics.fmean(ious))
    assert summary["spread"]["f2c"]["iou"]["mean"] == pytest.approx(statistics.fmean(ious))
    assert summary["spread"]["iou_f2c_minus_fixed"]["seeds"] == 1 and summary["fold_spread"]["iou_f2c_minus_fixed"][
        "seeds"] == 3
    # the shipped pair, trained on none of them, is scored on every shape
    shipped = {r["source"] for r in read_jsonl(out / "table" / "shipped.per_shape.jsonl") if "source" in r}
    assert shipped == every
    assert "over the folds" in said and "all s0" in said and "of 3 folds x seeds" in said
    # a rerun trains nothing and scores the same (the per-shape rows resume); without --folds it is other settings
    stamp = (out / "table" / "f2c_f1_s0" / "checkpoint.pt").stat().st_mtime_ns
    assert cs.main(args) == 0
    assert (out / "table" / "f2c_f1_s0" / "checkpoint.pt").stat().st_mtime_ns == stamp
    assert json.loads((out / "summary.json").read_text())["table"]["pooled"] == summary["pooled"]
    capsys.readouterr()
    assert cs.main(args[:6] + args[8:]) == 2
    assert "other settings" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cs.main(args[:7] + ["1"] + args[8:])
    assert "--folds 1: expected at least 2" in capsys.readouterr().err
