"""Checkpoints: finding them by contents (category, schedule), exporting, resuming checks; schedules.target_at."""

import math

import pytest
import torch
from synthetic_shapes import SyntheticTables

from fine2coarse import course
from fine2coarse.checkpoints import (
    FIXED_COUNT,
    checkpoint_info,
    export_checkpoint,
    find_checkpoint,
    find_fixed_count,
    list_checkpoints,
    load_model,
    read_checkpoint,
    read_training_checkpoint,
)
from fine2coarse.config import preset
from fine2coarse.files import atomic_torch_save
from fine2coarse.model import Fine2CoarseNet
from fine2coarse.schedules import count_at_epoch, integer_count, schedule_progress, target_at, target_count
from fine2coarse.train import read_log, train

CFG = preset("smoke").replace(device="cpu")


def write(path, category, schedule="half-cos", epoch=3):
    """A small inference checkpoint of `category` trained (so its config says) with `schedule`."""
    torch.manual_seed(0)
    cfg = CFG.replace(schedule=schedule)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_torch_save({"model": Fine2CoarseNet(cfg).state_dict(), "config": cfg.to_dict(), "epoch": epoch,
                       "meta": {"category": category}}, path)
    return path


def test_the_contents_decide_not_the_file_name(tmp_path):
    write(tmp_path / "chair_fixed_count.pt", "chair")  # misnamed: a fine-to-coarse chair
    write(tmp_path / "baseline.pt", "chair", FIXED_COUNT)
    write(tmp_path / "table.pt", "chair", FIXED_COUNT, epoch=1)  # a chair, whatever the name says
    write(tmp_path / "all.pt", None)
    assert find_checkpoint(tmp_path, "chair") == tmp_path / "chair_fixed_count.pt"
    assert find_checkpoint(tmp_path, None) == tmp_path / "all.pt"  # None: trained on several categories
    assert find_checkpoint(tmp_path, "table", missing_ok=True) is None
    with pytest.raises(FileNotFoundError, match="no fixed-count .* 'table' checkpoint"):
        find_checkpoint(tmp_path, "table", FIXED_COUNT)
    # two fixed-count chairs and neither has the conventional name: refused, naming both
    with pytest.raises(ValueError, match="2 fixed-count .*baseline.pt.*table.pt.*name the checkpoint"):
        find_checkpoint(tmp_path, "chair", FIXED_COUNT)
    # ... the conventional name decides between several
    write(tmp_path / "sub" / "chair_fixed_count.pt", "chair", FIXED_COUNT)
    assert find_checkpoint(tmp_path, "chair", FIXED_COUNT) == tmp_path / "sub" / "chair_fixed_count.pt"
    with pytest.raises(ValueError, match="2 fixed-count"):
        find_checkpoint(tmp_path, "chair", FIXED_COUNT, recursive=False)
    assert find_checkpoint(tmp_path, "chair", schedule="half-cos") == tmp_path / "chair_fixed_count.pt"


def test_unreadable_files_are_skipped_with_one_line(tmp_path, capsys):
    write(tmp_path / "chair.pt", "chair")
    (tmp_path / "broken.pt").write_bytes(b"not a checkpoint")
    found = list_checkpoints(tmp_path)
    assert [c.path.name for c in found] == ["chair.pt"]
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "broken.pt: not a fine2coarse checkpoint" in err[0]
    info = checkpoint_info(tmp_path / "chair.pt")
    assert (info.category, info.schedule, info.epoch) == ("chair", "half-cos", 3)
    write(tmp_path / "chair.pt", "chair", FIXED_COUNT)  # replaced: read again, not the remembered answer
    assert checkpoint_info(tmp_path / "chair.pt").schedule == FIXED_COUNT
    with pytest.raises(FileNotFoundError, match="no such folder"):
        list_checkpoints(tmp_path / "none")


def test_the_fixed_count_baseline_beside_a_checkpoint(tmp_path):
    f2c = write(tmp_path / "runs" / "f2c" / "checkpoint.pt", "chair")
    assert find_fixed_count(f2c) is None
    write(tmp_path / "runs" / "other" / "checkpoint.pt", "table", FIXED_COUNT)  # another category
    assert find_fixed_count(f2c) is None
    fixed = write(tmp_path / "runs" / "fixed" / "checkpoint.pt", "chair", FIXED_COUNT)
    assert find_fixed_count(f2c) == fixed
    beside_run = write(tmp_path / "runs" / "chair.pt", "chair")  # here/checkpoint.pt is a sibling run's too: once
    write(tmp_path / "runs" / "checkpoint.pt", "chair", FIXED_COUNT)
    assert find_fixed_count(beside_run) == tmp_path / "runs" / "checkpoint.pt"
    write(tmp_path / "runs" / "fixed2" / "checkpoint.pt", "chair", FIXED_COUNT)
    with pytest.raises(ValueError, match="beside .*f2c.*2 fixed-count"):
        find_fixed_count(f2c)
    # the shipped layout: <category>.pt beside <category>_fixed_count.pt
    shipped = course.checkpoints_dir()
    assert find_fixed_count(shipped / "chair.pt") == shipped / "chair_fixed_count.pt"
    assert course.checkpoint("table") == shipped / "table.pt"
    assert course.checkpoint("table", fixed_count=True) == shipped / "table_fixed_count.pt"
    assert read_checkpoint(course.checkpoint("human", fixed_count=True))["config"]["schedule"] == FIXED_COUNT


def test_export_keeps_the_network_and_drops_the_optimiser(tmp_path):
    cfg = CFG.replace(epochs=2)
    train(cfg, tmp_path / "run", dataset=SyntheticTables(4, cfg.num_points, cfg.num_volume_points), progress=False,
          category="table")
    full = read_checkpoint(tmp_path / "run" / "checkpoint.pt")
    export_checkpoint(full, tmp_path / "table.pt", {"train_data": "synthetic"})
    small = read_checkpoint(tmp_path / "table.pt")
    assert set(small) == {"model", "config", "epoch", "meta"}
    assert small["meta"] == {**full["meta"], "train_data": "synthetic"}
    for k, v in full["model"].items():
        w = small["model"][k]
        assert w.dtype == (torch.float16 if v.is_floating_point() else v.dtype), k
        assert torch.equal(w, v.half() if v.is_floating_point() else v), k
    model, cfg2, meta = load_model(tmp_path / "table.pt")
    assert cfg2 == cfg and meta["epoch"] == 2 and meta["category"] == "table"
    with pytest.raises(ValueError, match="holds no optimiser state"):
        read_training_checkpoint(tmp_path / "table.pt", cfg)
    assert read_training_checkpoint(tmp_path / "run" / "checkpoint.pt", cfg.replace(threads=1, num_workers=3))
    with pytest.raises(ValueError, match=r"differs from the requested one in \['lr'\]"):
        read_training_checkpoint(tmp_path / "run" / "checkpoint.pt", cfg.replace(lr=0.5))


class MarkedTables(SyntheticTables):
    """SyntheticTables that leave a file `made_by_worker<id>` in `folder` for each DataLoader worker that made
    an item."""

    def __init__(self, folder, *args):
        super().__init__(*args)
        self.folder = folder

    def __getitem__(self, i):
        info = torch.utils.data.get_worker_info()
        if info is not None:
            (self.folder / f"made_by_worker{info.id}").touch()
        return super().__getitem__(i)


def test_worker_processes_train_the_same_network(tmp_path):
    """num_workers > 0: the items come from DataLoader workers, the weights and the log are the same bit for bit."""
    cfg = CFG.replace(epochs=2)
    ds = lambda: MarkedTables(tmp_path, 6, cfg.num_points, cfg.num_volume_points)  # noqa: E731
    train(cfg, tmp_path / "main", dataset=ds(), progress=False)
    assert not list(tmp_path.glob("made_by_worker*"))
    train(cfg.replace(num_workers=2), tmp_path / "workers", dataset=ds(), progress=False)
    assert sorted(p.name for p in tmp_path.glob("made_by_worker*")) == ["made_by_worker0", "made_by_worker1"]
    a = torch.load(tmp_path / "main" / "checkpoint.pt", weights_only=True)
    b = torch.load(tmp_path / "workers" / "checkpoint.pt", weights_only=True)
    for k, v in a["model"].items():
        assert torch.equal(v, b["model"][k]), k
    assert torch.equal(a["rng"]["torch"], b["rng"]["torch"])
    strip = lambda log: [{k: v for k, v in r.items() if k != "seconds"} for r in log]  # noqa: E731
    assert strip(read_log(tmp_path / "main")) == strip(read_log(tmp_path / "workers"))


@pytest.mark.parametrize("kind", ["half-cos", "linear", "exp", "constant"])
@pytest.mark.parametrize("span", [1.0, 0.5, 0.3])
def test_target_at_is_gamma_at_the_spanned_progress_and_its_integer(kind, span):
    for epoch in range(0, 21):
        phi = epoch / 20
        t = target_at(phi, kind, 64, 6, span)
        reference = target_count(min(phi / span, 1.0), kind, 64, 6)
        assert t.gamma == reference == target_count(schedule_progress(phi, span), kind, 64, 6)
        assert t.count == integer_count(reference, 6, 64) == max(6, min(64, math.floor(reference + 0.5)))
        assert count_at_epoch(epoch, 20, kind, 64, 6, span) == t.count
        if phi >= span:  # after the span Gamma holds its last value
            assert t == target_at(1.0, kind, 64, 6)
