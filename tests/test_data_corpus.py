"""The variety corpus: every sub-type is one watertight manifold with exact part labels in the category's
id set, upright with its front at +z (the lying and tilted humans: turned as their sub-type says);
ProceduralCorpus items are reproducible (twice the same index, DataLoader workers, epochs) and are what
prepare would sample; `--data procedural:...` trains."""

import numpy as np
import pytest
import torch
import trimesh
from common import assert_same_mesh

from fine2coarse.data.corpus import TEST_OFFSET, ProceduralCorpus, is_procedural, open_procedural, parse_spec
from fine2coarse.data.generators import (
    CATEGORIES,
    PART_NAMES,
    SUBTYPES,
    VARIETY_MODULES,
    VARIETY_SUBTYPES,
    generate_shape,
    generate_variety_shape,
    human_variety,
)
from fine2coarse.data.normalize import normalize_vertices

PER_SUBTYPE = 2  # shapes per sub-type (indices i, i + k: the sub-type follows the index)
CASES = [(cat, st) for cat in CATEGORIES for st in VARIETY_SUBTYPES[cat]]


def _shapes(cat, st):
    k = len(VARIETY_SUBTYPES[cat])
    pos = VARIETY_SUBTYPES[cat].index(st)
    return [generate_variety_shape(cat, 0, pos + j * k) for j in range(PER_SUBTYPE)]


@pytest.fixture(scope="module")
def corpus_shapes():
    return {case: _shapes(*case) for case in CASES}


def test_variety_extends_the_original_subtypes():
    for cat in CATEGORIES:
        names = VARIETY_SUBTYPES[cat]
        assert names[: len(SUBTYPES[cat])] == SUBTYPES[cat]
        assert len(set(names)) == len(names) and len(names) >= len(SUBTYPES[cat]) + 7, (cat, names)
        assert VARIETY_MODULES[cat].PART_NAMES == PART_NAMES[cat]


@pytest.mark.parametrize("category,subtype", CASES)
def test_every_subtype_watertight_one_component_with_its_parts(corpus_shapes, category, subtype):
    for s in corpus_shapes[(category, subtype)]:
        assert s.subtype == subtype and s.category == category
        m = trimesh.Trimesh(s.vertices, s.faces, process=True)
        where = (category, subtype, s.index)
        assert m.is_watertight and m.is_winding_consistent, where
        assert len(m.split(only_watertight=False)) == 1, where
        assert m.volume > 0, where
        assert s.part_names == PART_NAMES[category]
        assert s.face_labels.shape == (len(s.faces),) and s.face_labels.dtype == np.int16
        assert (s.face_labels >= 0).all() and (s.face_labels < len(PART_NAMES[category])).all(), where
        assert set(np.unique(s.face_labels).tolist()) == set(s.parts_used), where
        # every declared part holds a real share of the surface, not a sliver of a face
        area = trimesh.Trimesh(s.vertices, s.faces, process=False).area_faces
        for label in s.parts_used:
            assert area[s.face_labels == label].sum() > 1e-3 * area.sum(), (where, label)


def _centroid(s, label):
    return s.vertices[s.faces[s.face_labels == label]].reshape(-1, 3).mean(0)


@pytest.mark.parametrize("category", CATEGORIES)
def test_upright_with_the_front_at_plus_z(corpus_shapes, category):
    for st in VARIETY_SUBTYPES[category]:
        for s in corpus_shapes[(category, st)]:
            where = (st, s.index)
            if category in ("chair", "table"):
                assert -0.01 < s.vertices[:, 1].min() < 0.005, where  # on the floor y = 0 (polygonal wheels, rockers)
            if category == "chair":
                assert {1, 2} <= set(s.parts_used), where  # a seat and something that carries it
                if 0 in s.parts_used:  # the back is behind (-z) and above the seat
                    back, seat = _centroid(s, 0), _centroid(s, 1)
                    assert back[2] < seat[2] and back[1] > seat[1], where
            elif category == "table":
                assert _centroid(s, 0)[1] > _centroid(s, 1)[1], where
            elif category == "airplane":
                ext = np.ptp(s.vertices, 0)
                assert ext[1] < max(ext[0], ext[2]), where
                body = s.vertices[s.faces[s.face_labels == 0]].reshape(-1, 3)
                assert np.ptp(body[:, 2]) > 2 * np.ptp(body[:, 1]), where  # the fuselage runs along z
                tail = _centroid(s, 2)
                assert tail[2] < body[:, 2].mean(), where  # the tail is at the back: the nose at +z
            else:
                assert {0, 1, 2, 3} == set(s.parts_used)
                if st not in human_variety.TURNED:
                    assert _centroid(s, 0)[1] > _centroid(s, 3)[1], where  # head above legs
                    continue
                # a turned body: the recorded turn is a rotation taking the body's up (y) where the sub-type says
                R = np.asarray(s.params["turn"])
                assert np.allclose(R @ R.T, np.eye(3), atol=1e-9) and np.isclose(np.linalg.det(R), 1.0), where
                tip = np.degrees(np.arccos(np.clip(R[1, 1], -1.0, 1.0)))  # angle between R y and y
                assert (75 - 1e-6 <= tip <= 105 + 1e-6) if st == "lying" else (20 - 1e-6 <= tip <= 160 + 1e-6), where
                assert s.params["pose"] in human_variety.POSES, where


@pytest.mark.parametrize("category, slab, height, thickness", [("chair", 1, "seat_height", "seat_thickness"),
                                                              ("table", 0, "height", "top_thickness")])
def test_chunky_slab_is_as_thick_as_recorded(corpus_shapes, category, slab, height, thickness):
    """The `chunky` sub-types: a slab (the seat, the top) of the recorded thickness whose top is at the recorded
    height, 12-45 % of it thick: measured on the mesh, not read back from the parameters."""
    for s in corpus_shapes[(category, "chunky")]:
        y = s.vertices[s.faces[s.face_labels == slab]].reshape(-1, 3)[:, 1]
        H, t = s.params[height], s.params[thickness]
        assert np.isclose(y.max(), H, atol=1e-6) and np.isclose(np.ptp(y), t, atol=1e-6), (s.index, y.max(), np.ptp(y))
        assert 0.12 - 1e-9 <= t / H <= 0.45 + 1e-9, (s.index, t / H)
        if category == "chair":
            ext = np.ptp(s.vertices, 0)
            assert H <= 1.1 * ext[0] + 1e-9, s.index  # as low as half its width


@pytest.mark.parametrize("category", CATEGORIES)
def test_variety_shapes_deterministic_and_apart_from_the_bundled_stream(category):
    a, b = generate_variety_shape(category, 5, 3), generate_variety_shape(category, 5, 3)
    assert_same_mesh(a, b)
    c = generate_variety_shape(category, 6, 3)
    assert a.subtype == c.subtype and (a.vertices.shape != c.vertices.shape or not np.allclose(a.vertices, c.vertices))
    # the same original sub-type and index as the bundled collection, drawn from another stream
    d, e = generate_variety_shape(category, 0, 0), generate_shape(category, 0, 0)
    assert d.subtype == e.subtype and (d.vertices.shape != e.vertices.shape or not np.allclose(d.vertices, e.vertices))


def test_unknown_variety_category_or_subtype():
    with pytest.raises(ValueError, match="unknown category 'boat'"):
        generate_variety_shape("boat")
    with pytest.raises(ValueError, match="unknown subtype 'throne'"):
        generate_variety_shape("chair", subtype="throne")


# ---- ProceduralCorpus ----------------------------------------------------------------------------
def _same(x, y):
    assert x.keys() == y.keys()
    for k in x:
        if torch.is_tensor(x[k]):
            assert torch.equal(x[k], y[k]), k
        else:
            assert x[k] == y[k], k


def test_corpus_item_contract_and_same_item_twice():
    ds = ProceduralCorpus("chair", seed=3, length=5, num_surface_points=300, num_volume_points=200)
    a, b = ds[4], ds[4]
    _same(a, b)
    assert a["surface_points"].shape == (300, 3) and a["surface_normals"].shape == (300, 3)
    assert a["volume_points"].shape == (200, 3) and a["surface_labels"].dtype == torch.int64
    assert a["index"] == 4
    assert set(a["surface_labels"].unique().tolist()) <= {0, 1, 2, 3}
    for key in ("surface_points", "volume_points"):
        assert a[key].abs().max() <= 0.5 + 1e-6  # the normalised frame: unit bounding-box diagonal
    assert torch.allclose(a["surface_normals"].norm(dim=1), torch.ones(300), atol=1e-4)
    with pytest.raises(IndexError, match="out of range"):
        ds[5]


def test_corpus_samples_lie_on_and_inside_the_shape():
    """Surface samples lie on the normalised mesh, volume samples inside it (trimesh's ray test, an
    independent reference for a watertight mesh), part labels are those of the nearest face."""
    ds = ProceduralCorpus("airplane", seed=1, length=3, num_surface_points=400, num_volume_points=300)
    item = ds[2]
    s = ds.shape(2)
    V = normalize_vertices(s.vertices)[0]
    mesh = trimesh.Trimesh(V, s.faces, process=False)
    closest, dist, face = trimesh.proximity.closest_point(mesh, item["surface_points"].numpy().astype(np.float64))
    assert dist.max() < 1e-5
    agree = (s.face_labels[face] == item["surface_labels"].numpy()).mean()
    assert agree > 0.97  # points on an edge between two parts may snap to the neighbour's face
    inside = mesh.contains(item["volume_points"].numpy().astype(np.float64))
    assert inside.mean() > 0.98


def test_corpus_epochs_and_modes():
    ds = ProceduralCorpus("table", seed=0, length=3, num_surface_points=128, num_volume_points=64)
    a = ds[1]
    ds.set_epoch(1)
    b = ds[1]
    assert not torch.equal(a["surface_points"], b["surface_points"])  # new points every epoch (training)
    assert ds.shape_key(1) == ("table", 1)
    ev = ProceduralCorpus("table", seed=0, length=3, num_surface_points=128, num_volume_points=64, train=False)
    e0 = ev[1]
    ev.set_epoch(5)
    _same(e0, ev[1])  # evaluation: the same subset on every call
    fresh = ProceduralCorpus("table", seed=0, length=3, fresh_shapes=True, num_surface_points=64, num_volume_points=32)
    fresh.set_epoch(2)
    assert fresh.shape_key(0) == ("table", 6)  # epoch e reads shapes e * length ...
    test = ProceduralCorpus("table", seed=0, length=3, split="test", num_surface_points=64, num_volume_points=32)
    assert test.shape_key(0) == ("table", TEST_OFFSET)
    cached = ProceduralCorpus("table", seed=0, length=2, cache=True, num_surface_points=64, num_volume_points=32)
    c0 = cached[0]
    assert len(cached._cache[0]["surface_points"]) == 128  # a pool of pool_factor x the points
    cached.set_epoch(1)
    c1 = cached[0]
    assert not torch.equal(c0["surface_points"], c1["surface_points"])
    pool = {tuple(p) for p in cached._cache[0]["surface_points"].tolist()}
    assert all(tuple(p) in pool for p in c1["surface_points"].tolist())
    mixed = ProceduralCorpus(None, seed=0, length=8, num_surface_points=64, num_volume_points=32)
    assert [mixed.shape_key(i)[0] for i in range(4)] == list(CATEGORIES)


def test_workers_give_the_same_items():
    ds = ProceduralCorpus("human", seed=2, length=4, num_surface_points=96, num_volume_points=48)
    ds.set_epoch(3)
    serial = [ds[i] for i in range(4)]
    loader = torch.utils.data.DataLoader(ds, batch_size=None, shuffle=False, num_workers=2)
    for a, b in zip(serial, loader):
        _same(a, b)


def test_fill_cache_in_worker_processes_gives_the_same_items():
    serial = ProceduralCorpus("chair", seed=4, length=4, cache=True, num_surface_points=64, num_volume_points=32)
    parallel = ProceduralCorpus("chair", seed=4, length=4, cache=True, num_surface_points=64, num_volume_points=32)
    assert parallel.fill_cache(workers=2) == 4 and parallel.fill_cache(workers=2) == 0  # done once
    for i in range(4):
        _same(serial[i], parallel[i])
    with pytest.raises(ValueError, match="fill_cache needs cache=True"):
        ProceduralCorpus("chair", length=2).fill_cache()


def test_corpus_bad_arguments_one_line():
    with pytest.raises(ValueError, match="unknown category 'sofa'"):
        ProceduralCorpus("sofa")
    with pytest.raises(ValueError, match="length 0"):
        ProceduralCorpus("chair", length=0)
    with pytest.raises(ValueError, match="split 'val'"):
        ProceduralCorpus("chair", split="val")


def test_procedural_spec():
    assert is_procedural("procedural:chair") and not is_procedural("data_samples/shapes")
    assert parse_spec("procedural:chair") == {"category": "chair"}
    assert parse_spec("procedural:all:100:4:cached") == {"category": None, "length": 100, "seed": 4,
                                                        "fresh_shapes": False, "cache": True}
    for bad, msg in (("procedural:boat", "unknown category 'boat'"), ("procedural:chair:many", "length 'many'"),
                     ("procedural:chair:0", "length 0"), ("procedural:chair:9:1:slow", "mode 'slow'")):
        with pytest.raises(ValueError, match=msg):
            parse_spec(bad)


def test_train_on_the_procedural_corpus(tmp_path):
    from fine2coarse.config import resolve
    from fine2coarse.train import open_dataset, train

    cfg = resolve("smoke").override(["epochs=1", "threads=1"])
    ds = open_dataset(cfg, "procedural:chair:4", None)
    assert isinstance(ds, ProceduralCorpus) and ds.fresh_shapes and len(ds) == 4
    assert ds[0]["surface_points"].shape == (cfg.num_points, 3)
    with pytest.raises(ValueError, match="names category 'chair' but --category is 'table'"):
        open_procedural("procedural:chair", cfg, "table")
    rec = train(cfg, tmp_path / "run", data="procedural:chair:4", category="chair", progress=False)
    assert np.isfinite(rec["loss"]) and (tmp_path / "run" / "checkpoint.pt").is_file()


def test_generate_variety_on_the_command_line(tmp_path):
    from fine2coarse.cli import main
    from fine2coarse.data.io import load_mesh

    assert main(["generate", "--category", "table", "--count", "2", "--start", "5", "--variety",
                 "--out", str(tmp_path), "--quiet"]) == 0
    raw = load_mesh(tmp_path / "table_0006.ply")
    s = generate_variety_shape("table", 0, 6)
    assert raw.subtype == s.subtype == VARIETY_SUBTYPES["table"][6]
    np.testing.assert_array_equal(raw.labels, s.face_labels)


def test_is_clean_rejects_what_the_corpus_must_not_yield():
    from fine2coarse.data.generators import is_clean
    from fine2coarse.data.parts import Assembly, box

    a = Assembly(("top", "support"))
    a.add(0, box((0, 1, 0), (1, 0.1, 1)))  # y 0.95 .. 1.05
    a.add(1, box((0, 0.55, 0), (0.1, 0.9, 0.1)))  # y 0.1 .. 1.0: reaches into the top
    assert is_clean(a.build())
    a.add(1, box((3, 0.5, 0), (0.1, 0.8, 0.1)))  # a part floating apart: two components
    assert not is_clean(a.build())
    inside = Assembly(("top", "support"))
    inside.add(0, box((0, 1, 0), (1, 0.1, 1)))
    inside.add(1, box((0, 1, 0), (0.1, 0.05, 0.1)))  # swallowed by the top: a declared part with no faces
    assert not is_clean(inside.build())


def test_gallery_script_renders(tmp_path):
    import importlib.util
    from pathlib import Path

    pytest.importorskip("pyvista")
    path = Path(__file__).resolve().parents[1] / "scripts" / "make_corpus_gallery.py"
    spec = importlib.util.spec_from_file_location("make_corpus_gallery", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.main(["--category", "table", "--count", "2", "--columns", "2", "--out", str(tmp_path)]) == 0
    import imageio.v3 as iio

    img = iio.imread(tmp_path / "corpus_table.png")
    assert img.shape[:2] == (270, 600) and img.reshape(-1, img.shape[-1]).std(0).max() > 10  # not blank


def test_expected_batch_from_the_exact_volume():
    """Candidates needed = margin x count x vol(box) / vol(shape): a box fills its box, an octahedron
    with vertices at +-1 on the axes fills 1/6 of it (4/3 of 8); an open sheet has no volume."""
    from fine2coarse.data.sampling import expected_batch, sample_volume

    box = trimesh.creation.box((1.0, 2.0, 3.0))
    assert expected_batch(box.vertices, box.faces, 1000) == int(np.ceil(1.15 * 1000)) + 64
    octa = trimesh.Trimesh(np.vstack([np.eye(3), -np.eye(3)]),
                           [[0, 1, 2], [1, 3, 2], [3, 4, 2], [4, 0, 2], [1, 0, 5], [3, 1, 5], [4, 3, 5], [0, 4, 5]])
    assert octa.is_watertight and octa.volume > 0
    assert expected_batch(octa.vertices, octa.faces, 1000) == int(np.ceil(1.15 * 1000 * 6.0)) + 64
    sheet = trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    assert expected_batch(sheet.vertices, sheet.faces, 10) is None
    X = sample_volume(octa.vertices, octa.faces, 500, np.random.default_rng(0), first_batch=100)
    assert X.shape == (500, 3) and (np.abs(X).sum(1) <= 1 + 1e-6).all()  # |x|+|y|+|z| <= 1 inside


def test_the_any_corpus_mixes_every_category_and_the_assemblies():
    from fine2coarse.data.generators import CORPUS_CATEGORIES

    assert CORPUS_CATEGORIES == CATEGORIES + ("assembly",)
    assert parse_spec("procedural:any:1280:0:cached")["category"] == "any"
    assert parse_spec("procedural:assembly")["category"] == "assembly"
    ds = ProceduralCorpus("any", length=10, num_surface_points=64, num_volume_points=32, train=False)
    assert [ds.shape_key(i) for i in range(10)] == [(c, k) for k in range(2) for c in CORPUS_CATEGORIES]
    assert ds.arrays(4)["category"] == "assembly" and ds[4]["surface_points"].shape == (64, 3)
    assert ProceduralCorpus(None, length=8).categories == CATEGORIES  # 'all' stays the four
