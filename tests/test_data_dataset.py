"""PreparedDataset / ShapeDataset / make_loader, and the bundled data_samples."""

import numpy as np
import pytest
import torch

from fine2coarse import grid
from fine2coarse.data.dataset import SAMPLES, PreparedDataset, ShapeDataset, make_loader, occupancy_of
from fine2coarse.data.export import write_shape
from fine2coarse.data.generators import CATEGORIES, PART_NAMES, SUBTYPES, generate_shape
from fine2coarse.data.prepare import PrepareSettings, prepare

CONTRACT = {"surface_points", "surface_normals", "surface_labels", "part_names", "volume_points", "occupancy",
            "center", "scale", "category", "source", "subtype"}


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    root = tmp_path_factory.mktemp("small")
    for cat in ("chair", "table"):
        for i in range(5):
            write_shape(generate_shape(cat, 0, i), root / "in" / cat / f"{cat}_{i:04d}.ply")
    prepare(root / "in", root / "ds", PrepareSettings(points=300, volume_points=200, occupancy=False), progress=False)
    return root / "ds"


def test_records_and_load(small):
    ds = PreparedDataset(small)
    assert len(ds.records()) == 10 and ds.categories() == ["chair", "table"]
    assert len(ds.records(split="test")) == 2 and len(ds.records(split="train", category="chair")) == 4
    a = ds.load(ds.records(category="table")[0])
    assert a["category"] == "table" and a["part_names"] == ["top", "support"]
    assert a["surface_points"].shape == (300, 3)
    with pytest.raises(ValueError, match="split 'val': expected 'train', 'test' or None"):
        ds.records(split="val")
    with pytest.raises(FileNotFoundError, match="no manifest.csv"):
        PreparedDataset(small / "chair")


def test_shape_dataset_items(small):
    d = ShapeDataset(small, split="train", num_points=128, num_volume_points=64)
    assert len(d) == 8
    item = d[3]
    assert item["surface_points"].shape == (128, 3) and item["surface_points"].dtype == torch.float32
    assert item["surface_normals"].shape == (128, 3) and item["surface_normals"].dtype == torch.float32
    assert item["surface_labels"].shape == (128,) and item["surface_labels"].dtype == torch.int64
    assert item["volume_points"].shape == (64, 3) and item["volume_points"].dtype == torch.float32
    assert item["index"] == 3
    # the subset is part of the stored samples, without repeats when P >= N
    stored = d.data.load(d.records[3])["surface_points"]
    rows = {tuple(p) for p in stored.tolist()}
    assert all(tuple(p) in rows for p in item["surface_points"].tolist())
    assert len({tuple(p) for p in item["surface_points"].tolist()}) == 128
    # more points than stored: drawn with replacement
    assert ShapeDataset(small, num_points=1000)[0]["surface_points"].shape == (1000, 3)


def test_per_epoch_resampling_in_training_and_fixed_evaluation(small):
    train = ShapeDataset(small, split="train", num_points=64, train=True, seed=0)
    a = train[0]["surface_points"]
    assert torch.equal(a, train[0]["surface_points"])  # the same within an epoch
    train.set_epoch(1)
    assert not torch.equal(a, train[0]["surface_points"])
    ev = ShapeDataset(small, split="test", num_points=64, train=False, seed=0)
    b = ev[1]["surface_points"]
    ev.set_epoch(5)
    assert torch.equal(b, ev[1]["surface_points"])
    assert torch.equal(b, ShapeDataset(small, split="test", num_points=64, train=False, seed=0)[1]["surface_points"])
    other_seed = ShapeDataset(small, split="test", num_points=64, train=False, seed=1)
    assert not torch.equal(b, other_seed[1]["surface_points"])


def test_loader_batches(small):
    d = ShapeDataset(small, split="train", category="chair", num_points=32, num_volume_points=16)
    batches = list(make_loader(d, batch_size=3, seed=0))
    assert [b["surface_points"].shape for b in batches] == [torch.Size([3, 32, 3])] + [torch.Size([1, 32, 3])]
    assert batches[0]["volume_points"].shape == (3, 16, 3) and batches[0]["index"].dtype == torch.int64
    order = [b["index"].tolist() for b in make_loader(d, batch_size=4, seed=0)]
    assert order == [b["index"].tolist() for b in make_loader(d, batch_size=4, seed=0)]
    assert sorted(sum(order, [])) == [0, 1, 2, 3]
    ev = ShapeDataset(small, split="test", train=False, num_points=32)
    assert [b["index"].tolist() for b in make_loader(ev, batch_size=8)] == [[0, 1]]  # not shuffled
    with pytest.raises(ValueError, match="no ok shapes with split='train' category='sofa'"):
        ShapeDataset(small, category="sofa")


def test_occupancy_from_stored_mesh(small):
    ds = PreparedDataset(small)
    a = ds.load(ds.records()[0])
    assert "occupancy" not in a and "mesh_vertices" in a
    occ = occupancy_of(a, resolution=32)
    assert occ.shape == (32**3,) and 0 < occ.mean() < 0.3


# -------------------------------------------------------------------------------------------------
def test_data_samples_contract():
    ds = PreparedDataset(SAMPLES)
    for cat in CATEGORIES:
        rows = ds.records(category=cat)
        assert len(rows) == 40
        assert sum(r["split"] == "test" for r in rows) == 8
        assert {r["subtype"] for r in rows} == set(SUBTYPES[cat])
    size = sum(f.stat().st_size for f in SAMPLES.rglob("*") if f.is_file())
    assert size < 14 * 2**20, size
    for r in ds.records()[::23]:
        a = ds.load(r)
        assert CONTRACT <= set(a)
        assert a["part_names"] == list(PART_NAMES[a["category"]])
        assert a["surface_points"].shape == (4096, 3) and a["volume_points"].shape == (4096, 3)
        occ = occupancy_of(a)
        assert occ.shape == (grid.RESOLUTION**3,) and occ.any()


def test_data_samples_regenerate_exactly(tmp_path):
    """scripts/make_data_samples.py's pipeline reproduces the bundled files byte for byte."""
    picks = [("human", 1), ("table", 5)]
    for cat, i in picks:
        write_shape(generate_shape(cat, 0, i), tmp_path / "in" / cat / f"{cat}_{i:04d}.ply")
    prepare(tmp_path / "in", tmp_path / "ds", PrepareSettings(seed=0), progress=False)
    for cat, i in picks:
        name = f"{cat}/{cat}_{i:04d}.npz"
        assert (tmp_path / "ds" / name).read_bytes() == (SAMPLES / name).read_bytes(), name


def test_data_samples_labels_cover_the_parts():
    ds = PreparedDataset(SAMPLES)
    for cat in CATEGORIES:
        seen = set()
        for r in ds.records(category=cat):
            L = ds.load(r)["surface_labels"]
            assert L.min() >= 0  # procedural shapes are fully labelled
            seen |= set(np.unique(L).tolist())
        assert seen == set(range(len(PART_NAMES[cat])))
