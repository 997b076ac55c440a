"""scripts/make_checkpoints.py: the two-stage recipe (the cpu preset's run, then Gamma held at kappa_min) on a tiny
budget, its shipped file, its log, and the rerun that finds it up to date."""

import importlib.util
import json
from pathlib import Path

import pytest

from fine2coarse.checkpoints import FIXED_COUNT, find_checkpoint, read_checkpoint

ROOT = Path(__file__).resolve().parents[1]


def _script():
    spec = importlib.util.spec_from_file_location("make_checkpoints", ROOT / "scripts" / "make_checkpoints.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_two_stages_ship_one_fine_to_coarse_checkpoint(tmp_path, capsys):
    mk = _script()
    out, runs = tmp_path / "ck", tmp_path / "runs"
    args = ["--train-data", "bundled", "--categories", "table", "--out", str(out), "--runs", str(runs),
            "--set", "threads=1", "steps=16", "warmup_steps=2", "--hold-steps", "8"]
    assert mk.main(args) == 0
    f2c, fixed = read_checkpoint(out / "table.pt"), read_checkpoint(out / "table_fixed_count.pt")
    stage1 = read_checkpoint(runs / "table" / "stage1.pt")
    # the shipped file keeps the schedule that made it (so the finders tell the two apart) and counts both stages
    assert f2c["config"]["schedule"] == stage1["config"]["schedule"] != FIXED_COUNT
    assert fixed["config"]["schedule"] == FIXED_COUNT
    assert find_checkpoint(out, "table") == out / "table.pt"
    assert find_checkpoint(out, "table", FIXED_COUNT) == out / "table_fixed_count.pt"
    hold = read_checkpoint(runs / "table_hold" / "checkpoint.pt")
    assert f2c["epoch"] == stage1["epoch"] + hold["epoch"] == f2c["meta"]["epochs"]
    assert f2c["meta"]["hold_steps"] == 8 and f2c["meta"]["hold_epochs"] == hold["epoch"]
    # stage 2 starts from stage 1's weights and ends elsewhere; the shipped weights are stage 2's (float16)
    key = next(k for k in hold["model"] if hold["model"][k].is_floating_point() and hold["model"][k].numel() > 8)
    assert not (stage1["model"][key] == hold["model"][key].half()).all()
    assert (f2c["model"][key] == hold["model"][key].half()).all()
    # the log: stage 1's records, then stage 2's with their epochs shifted, phi = 1 and stage "hold"
    log = [json.loads(x) for x in (out / "table.log.jsonl").read_text().splitlines()]
    assert [r["epoch"] for r in log] == list(range(f2c["epoch"]))
    assert [r.get("stage") for r in log] == [None] * stage1["epoch"] + ["hold"] * hold["epoch"]
    assert all(r["phi"] == 1.0 and r["target_count"] == f2c["meta"]["kappa_min"] for r in log[stage1["epoch"]:])
    capsys.readouterr()
    # a rerun trains nothing
    assert mk.main(args) == 0
    said = capsys.readouterr().out
    assert said.count("up to date") == 2 and "stage 2" not in said
    # another stage-2 budget is another recipe: stage 1 is kept, stage 2 runs again
    assert mk.main(args[:-1] + ["4"]) == 0
    said = capsys.readouterr().out
    assert "stage 1 done" in said and said.count("stage 2: 4 steps") == 2
    assert read_checkpoint(out / "table.pt")["meta"]["hold_steps"] == 4


def test_the_networks_named_start_from_twice_kappa_min_unless_set():
    mk = _script()
    assert mk.recipe_overrides("airplane", ["threads=1"]) == ["threads=1", "kappa_max=14"]
    assert mk.recipe_overrides("airplane", ["kappa_max=32"]) == ["kappa_max=32"]
    assert mk.recipe_overrides("chair", ["threads=1"]) == ["threads=1"]
    assert mk.recipe_overrides("human", ["threads=1"]) == ["threads=1", "kappa_max=14"]
    assert mk.recipe_overrides("human_fixed_count", ["threads=1"]) == ["threads=1"]
    # the shipped airplane and human files are what the recipe makes: make_checkpoints finds them up to date
    from fine2coarse.config import preset

    for category in ("airplane", "human"):
        for suffix in mk.VARIANTS:
            name = f"{category}{suffix}"
            target = ROOT / "data_samples" / "checkpoints" / f"{name}.pt"
            shipped = read_checkpoint(target)
            cfg = preset("cpu").override(mk.recipe_overrides(name, mk.TRAIN_SET) + mk.VARIANTS[suffix])
            assert mk.same_recipe(shipped, cfg, mk.TRAIN_DATA.format(category=category), category,
                                  mk.HOLD_STEPS), target
            assert shipped["config"]["kappa_max"] == (32 if name == "human_fixed_count" else 14)


def test_the_any_pair_is_one_network_for_every_category():
    """data_samples/checkpoints/any.pt and any_fixed_count.pt: trained on the "any" corpus (the four categories and
    the random part assemblies) by the recipe, category "any", and evaluate scores every category with them."""
    from fine2coarse import evaluate
    from fine2coarse.checkpoints import checkpoint_info
    from fine2coarse.config import preset
    from fine2coarse.data.generators import CORPUS_CATEGORIES

    mk = _script()
    assert mk.recipe_overrides("any", ["threads=1"]) == ["threads=1", "kappa_min=10", "kappa_max=20"]
    folder = ROOT / "data_samples" / "checkpoints"
    loaded = getattr(evaluate, "LoadedCheckpoint", None) or evaluate.Predictor
    for suffix in mk.VARIANTS:
        name = f"any{suffix}"
        target = folder / f"{name}.pt"
        shipped = read_checkpoint(target)
        assert shipped["meta"]["category"] == "any" and shipped["meta"]["kappa_min"] == 10, target
        assert shipped["meta"]["train_data"] == mk.TRAIN_DATA_BY_CATEGORY["any"] == "procedural:any:640:0:cached"
        cfg = preset("cpu").override(mk.recipe_overrides(name, mk.TRAIN_SET) + mk.VARIANTS[suffix])
        # the recipe, with the stage 2 the file records (its summary says how many held steps ran)
        hold = shipped["meta"].get("hold_steps", 0)
        assert mk.same_recipe(shipped, cfg, mk.TRAIN_DATA_BY_CATEGORY["any"], "any", hold), target
        summary = json.loads((folder / f"{name}.summary.json").read_text())
        assert summary["hold_steps"] == hold and summary["steps"] == cfg.steps == 10000
        assert checkpoint_info(target).schedule == (FIXED_COUNT if suffix else "half-cos")
        p = loaded(target)
        assert all(p.covers(c) for c in CORPUS_CATEGORIES) and p.covers("lamp")
        assert not loaded(folder / "chair.pt").covers("table")
    assert find_checkpoint(folder, "any") == folder / "any.pt"
    assert find_checkpoint(folder, "any", FIXED_COUNT) == folder / "any_fixed_count.pt"
    assert find_checkpoint(folder, "chair") == folder / "chair.pt"  # the category networks are found as before


def test_a_folder_with_the_any_network_scores_each_category_with_its_own(tmp_path):
    import shutil

    from fine2coarse.evaluate import evaluate

    folder, data = ROOT / "data_samples" / "checkpoints", ROOT / "data_samples" / "shapes"
    for name in ("chair.pt", "any.pt"):
        shutil.copy(folder / name, tmp_path / name)
    kw = dict(data=data, categories=["chair"], limit=1, with_baselines=False, progress=False)
    both, _ = evaluate([tmp_path], **kw)
    own, _ = evaluate([folder / "chair.pt"], **kw)
    anyone, _ = evaluate([folder / "any.pt"], **kw)
    assert both["chair"]["f2c"] == own["chair"]["f2c"] != anyone["chair"]["f2c"]
