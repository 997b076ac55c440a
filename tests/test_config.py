"""Config: the paper's values, presets, save/load round trips, overrides and rejected input."""

from __future__ import annotations

import dataclasses
import json

import pytest

from fine2coarse.config import PRESETS, Config, preset, resolve


def test_paper_defaults_are_the_papers_values():
    c = preset("paper")
    assert c == Config()
    assert (c.num_points, c.num_centres, c.num_neighbours, c.width) == (2048, 128, 32, 128)
    assert (c.encoder_layers, c.decoder_layers) == (6, 6)
    assert (c.kappa_max, c.kappa_min, c.kappa_min_for("chair"), c.kappa_min_for("airplane")) == (128, 7, 10, 7)
    assert c.schedule == "half-cos"
    assert (c.lambda_vol, c.lambda_surf, c.lambda_abs, c.alpha, c.beta) == (10.0, 1.0, 1e-3, 1.2, 0.8)
    assert (c.lr, c.warmup_epochs, c.epochs, c.batch_size, c.prune_threshold) == (1e-3, 5, 1000, 16, 0.01)
    assert [c.merge_threshold_for(k) for k in ("airplane", "chair", "table", "human")] == [1.2, 1.4, 1.0, 1.0]
    assert c.merge_threshold_for("lamp") == c.default_merge_threshold
    assert c.symmetry_threshold_for("table") == 1e-3 and c.symmetry_threshold_for("chair") == 5e-4
    assert c.kappa_min_for(None) == 7


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_presets_are_valid(name):
    c = preset(name)
    assert c.validate() is c
    assert c.kappa_min <= c.kappa_max and c.num_centres <= c.num_points


def test_smoke_preset_is_small():
    c = preset("smoke")
    assert c.epochs <= 10 and c.kappa_max <= 16 and c.num_points <= 512


def test_unknown_preset():
    with pytest.raises(ValueError, match="allowed presets"):
        preset("huge")


@pytest.mark.parametrize("suffix", [".yaml", ".yml", ".json"])
@pytest.mark.parametrize("name", sorted(PRESETS))
def test_save_load_round_trip(tmp_path, name, suffix):
    c = preset(name).override(["epochs=7", "schedule=linear", 'merge_threshold={"chair": 1.3}'])
    path = tmp_path / "sub" / f"config{suffix}"
    c.save(path)
    assert path.is_file() and not list(path.parent.glob("*.tmp"))
    back = Config.load(path)
    assert back == c
    assert back.to_dict() == c.to_dict()
    assert resolve(path) == c


def test_override_parses_types():
    c = Config().override(["epochs=10", "lr=0.0005", "schedule=exp", 'kappa_min_by_category={"chair": 12}'])
    assert c.epochs == 10 and isinstance(c.epochs, int)
    assert c.lr == 5e-4 and isinstance(c.lr, float)
    assert c.schedule == "exp"
    assert c.kappa_min_for("chair") == 12
    assert Config().override([]) == Config()


@pytest.mark.parametrize(
    "item,words",
    [
        ("nonsense=1", ["nonsense", "unknown"]),
        ("epochs", ["key=value"]),
        ("epochs=ten", ["epochs", "int"]),
        ("lr=fast", ["lr", "float"]),
        ("epochs=0", ["epochs", "range"]),
        ("lr=2", ["lr", "range", "1.0"]),
        ("schedule=sigmoid", ["schedule", "half-cos"]),
        ("device=tpu", ["device", "cuda"]),
        ("kappa_min=200", ["kappa_min", "kappa_max"]),
        ("merge_threshold=[1, 2]", ["merge_threshold", "JSON object"]),
    ],
)
def test_bad_overrides_name_the_key(item, words):
    with pytest.raises(ValueError) as e:
        Config().override([item])
    for w in words:
        assert w in str(e.value), (item, str(e.value))


def test_bad_values_rejected_at_construction():
    with pytest.raises(ValueError, match="num_points"):
        Config(num_points=8)
    with pytest.raises(ValueError, match="integer"):
        Config(epochs=2.5)
    with pytest.raises(ValueError, match="number"):
        Config(lambda_vol="ten")
    with pytest.raises(ValueError, match="kappa_min_by_category"):
        Config(kappa_min_by_category={"chair": 500})
    with pytest.raises(ValueError, match="num_neighbours"):
        Config(num_points=16, num_centres=16, num_neighbours=32)


def test_every_numeric_field_declares_its_range():
    for f in dataclasses.fields(Config):
        if f.type in ("int", "float", int, float):
            assert "range" in f.metadata, f.name
        assert "help" in f.metadata, f.name


def test_unknown_keys_in_a_file_are_rejected(tmp_path):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps({**Config().to_dict(), "learning_rate": 0.1}))
    with pytest.raises(ValueError) as e:
        Config.load(path)
    assert "learning_rate" in str(e.value) and str(path) in str(e.value)


def test_bad_files(tmp_path):
    with pytest.raises(FileNotFoundError, match="missing.yaml"):
        Config.load(tmp_path / "missing.yaml")
    (tmp_path / "c.toml").write_text("epochs = 3")
    with pytest.raises(ValueError, match=".yaml"):
        Config.load(tmp_path / "c.toml")
    with pytest.raises(ValueError, match=".json"):
        Config().save(tmp_path / "c.txt")
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    with pytest.raises(ValueError, match="mapping"):
        Config.load(tmp_path / "list.yaml")


def test_partial_file_fills_in_defaults(tmp_path):
    path = tmp_path / "partial.yaml"
    path.write_text("epochs: 3\nkappa_max: 16\n")
    c = Config.load(path)
    assert c.epochs == 3 and c.kappa_max == 16 and c.num_points == 2048


def test_replace_validates():
    c = Config()
    assert c.replace(epochs=3).epochs == 3 and c.epochs == 1000
    with pytest.raises(ValueError, match="warmup_epochs"):
        c.replace(warmup_epochs=-1)
