"""data.folds: K-fold views of a prepared dataset (every ok shape tested once, sizes within one, files shared)."""

import csv
import os

import numpy as np
import pytest

from fine2coarse.data.dataset import PreparedDataset, ShapeDataset
from fine2coarse.data.folds import assign_folds, fold_view
from tests.common import write_prepared


def _rows(n_chair: int, n_table: int, skipped: int = 1) -> list[dict]:
    rows = [{"source": f"c{i:02d}.obj", "status": "ok", "category": "chair"} for i in range(n_chair)]
    rows += [{"source": f"t{i:02d}.obj", "status": "ok", "category": "table"} for i in range(n_table)]
    rows += [{"source": f"bad{i}.obj", "status": "skipped", "category": ""} for i in range(skipped)]
    return rows


def test_every_ok_shape_is_in_one_fold_and_fold_sizes_differ_by_at_most_one():
    rows = _rows(44, 27)
    of = assign_folds(rows, 5)
    assert set(of) == {r["source"] for r in rows if r["status"] == "ok"}  # skipped rows get no fold
    for cat in ("c", "t"):
        sizes = np.bincount([k for s, k in of.items() if s.startswith(cat)], minlength=5)
        assert sizes.sum() == (44 if cat == "c" else 27) and sizes.max() - sizes.min() <= 1
    # fixed by the seed and independent of the rows' order; another seed deals the shapes otherwise
    assert assign_folds(rows[::-1], 5) == of
    assert assign_folds(rows, 5, seed=1) != of


def test_one_category_can_be_dealt_alone():
    rows = _rows(10, 3)
    of = assign_folds(rows, 4, category="chair")  # the 3 tables would be too few for 4 folds
    assert set(of) == {r["source"] for r in rows if r["category"] == "chair"}
    assert of == {s: k for s, k in assign_folds(_rows(10, 4), 4).items() if s.startswith("c")}
    with pytest.raises(ValueError, match="category 'sofa' has no ok shapes"):
        assign_folds(rows, 4, category="sofa")


def test_too_few_shapes_or_folds_is_an_error_naming_the_value():
    with pytest.raises(ValueError, match="'table' has 3 ok shapes, fewer than folds=4"):
        assign_folds(_rows(10, 3), 4)
    with pytest.raises(ValueError, match="folds=1: expected at least 2"):
        assign_folds(_rows(10, 3), 1)


def test_fold_views_test_every_shape_once_and_train_on_the_rest(tmp_path):
    data = write_prepared(tmp_path / "ds", n_train=7, n_test=3)  # 10 tables
    src = PreparedDataset(data)
    every = {r["source"] for r in src.records()}
    tested = []
    for k in range(3):
        view = PreparedDataset(fold_view(data, tmp_path / f"fold{k}", k, 3))
        test = {r["source"] for r in view.records("test")}
        train = {r["source"] for r in view.records("train")}
        assert test and not test & train and test | train == every
        tested.append(test)
        # the shapes' files are the original ones (linked), so the view loads the same arrays
        for r in view.records():
            a, b = data / r["file"], view.root / r["file"]
            assert a.read_bytes() == b.read_bytes()
        item = ShapeDataset(view.root, split="test", num_points=64, num_volume_points=32)[0]
        assert item["surface_points"].shape == (64, 3)
    assert set().union(*tested) == every and sum(map(len, tested)) == len(every)
    assert sorted(map(len, tested)) == [3, 3, 4]


def test_writing_a_view_again_gives_the_same_folder_and_relinks_a_changed_shape(tmp_path):
    data = write_prepared(tmp_path / "ds", n_train=4, n_test=2)
    view = fold_view(data, tmp_path / "v", 1, 2)
    manifest = (view / "manifest.csv").read_text()
    assert fold_view(data, tmp_path / "v", 1, 2) == view and (view / "manifest.csv").read_text() == manifest
    with open(data / "manifest.csv", newline="") as f:
        rel = next(csv.DictReader(f))["file"]
    (data / rel).unlink()  # the shape is prepared again: a new file under the old name
    np.savez(data / rel, **dict(np.load(view / rel, allow_pickle=False)), extra=np.zeros(1))
    fold_view(data, tmp_path / "v", 1, 2)
    assert (view / rel).read_bytes() == (data / rel).read_bytes()
    if hasattr(os, "link"):
        assert os.path.samefile(view / rel, data / rel)


def test_a_view_over_its_own_dataset_or_a_fold_out_of_range_is_refused(tmp_path):
    data = write_prepared(tmp_path / "ds", n_train=4, n_test=2)
    with pytest.raises(ValueError, match="cannot be written over its own dataset"):
        fold_view(data, data, 0, 2)
    with pytest.raises(ValueError, match="fold=2: expected 0 <= fold < folds=2"):
        fold_view(data, tmp_path / "v", 2, 2)
    assert (data / "manifest.csv").is_file() and not (tmp_path / "v").exists()
