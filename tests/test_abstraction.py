"""The one inference pipeline (fine2coarse/abstraction.py): the same cuboids as its steps done by hand,
surplus cuboids discarded without renumbering the others, and refinement inside the pipeline."""

from pathlib import Path

import numpy as np
import pytest

from fine2coarse.abstraction import abstract_batch, abstract_points, discard_surplus, keep_at_least_one
from fine2coarse.checkpoints import load_model
from fine2coarse.cuboids import CuboidSet
from fine2coarse.data.dataset import PreparedDataset
from fine2coarse.geometry import sample_surface
from fine2coarse.metrics import shape_metrics, shape_seed

SAMPLES = Path(__file__).resolve().parents[1] / "data_samples"
IDENTITY = [1.0, 0.0, 0.0, 0.0]


def test_a_speck_is_discarded_and_the_rest_keep_their_index_and_ancestors():
    import torch

    t = np.array([[-0.2, 0, 0], [0.2, 0, 0], [0.2, 0, 0.0], [0.0, 0.5, 0]])
    s = np.array([[0.15, 0.1, 0.1], [0.15, 0.1, 0.1], [0.005, 0.005, 0.005], [0.01, 0.01, 0.01]])
    cs = CuboidSet(np.tile(IDENTITY, (4, 1)), t, s, np.ones(4), np.array([9, 2, 4, 6]), [1 << 9, 0b101, 1 << 4, 1 << 6])
    r, tt, ss = cs.subset([0, 1]).tensors()
    pts = sample_surface(r, tt, ss, 500, generator=torch.Generator().manual_seed(0)).reshape(-1, 3).numpy()
    kept, surplus = discard_surplus(cs, pts)
    assert kept.index.tolist() == [9, 2] and kept.ancestors == [1 << 9, 0b101]
    assert surplus.index.tolist() == [4, 6]
    np.testing.assert_array_equal(kept.translation, t[:2])
    # no cuboid reaches the share: the best-covering one stays
    kept, surplus = discard_surplus(cs.subset([0, 1]), pts, share=0.6)
    assert len(kept) == 1 and len(surplus) == 1


def test_keep_at_least_one_marks_an_empty_prediction():
    cs = CuboidSet(np.tile(IDENTITY, (2, 1)), np.zeros((2, 3)), np.full((2, 3), 0.1), np.array([0.2, 0.4]),
                   np.array([0, 1]))
    out, empty = keep_at_least_one(cs)
    assert empty and out.existence.tolist() == [0.2, 1.0]
    assert keep_at_least_one(out)[1] is False


@pytest.fixture(scope="module")
def chair():
    from fine2coarse.checkpoints import load_model
    from fine2coarse.data.dataset import PreparedDataset

    model, cfg, meta = load_model(SAMPLES / "checkpoints" / "chair.pt")
    ds = PreparedDataset(SAMPLES / "shapes")
    shapes = [ds.load(r) for r in ds.records("test", "chair")[:3]]
    return model, cfg, shapes


def test_pipeline_equals_its_steps_by_hand_on_a_shipped_checkpoint(chair):
    from fine2coarse.inference import fit_point_count, predict_cuboid_sets
    from fine2coarse.merge import merge_cuboids
    from fine2coarse.metrics import shape_seed

    model, cfg, shapes = chair
    got = abstract_batch(model, cfg, shapes, seed=0, keep_surplus=True)
    for shape, ab in zip(shapes, got):
        pts = fit_point_count(shape["surface_points"], cfg.num_points, shape_seed(0, str(shape["source"])))
        (cs,) = predict_cuboid_sets(model, [pts], sources=[str(shape["source"])])
        expected = merge_cuboids(keep_at_least_one(cs)[0], cfg.merge_threshold_for("chair"), cfg.eps_size)
        np.testing.assert_allclose(ab.merged.translation, expected.translation, atol=1e-6)
        np.testing.assert_allclose(ab.merged.half_size, expected.half_size, atol=1e-6)
        assert ab.merged.ancestors == expected.ancestors and ab.surplus is None and ab.predicted is None
    one = abstract_points(model, cfg, shapes[0]["surface_points"], source=str(shapes[0]["source"]), keep_surplus=True,
                          category="chair")
    np.testing.assert_allclose(one.merged.translation, got[0].merged.translation, atol=1e-6)


def test_surplus_and_refinement_inside_the_pipeline_keep_indices(chair):
    model, cfg, shapes = chair
    raw = abstract_batch(model, cfg, shapes, keep_surplus=True)
    clean = abstract_batch(model, cfg, shapes)
    refined = abstract_batch(model, cfg, shapes, refine_steps=10, structure_moves=False)
    for r, c, f in zip(raw, clean, refined):
        assert set(c.kept.index) | set(c.surplus.index) == set(r.kept.index)
        assert len(c.kept) + len(c.surplus) == len(r.kept)
        assert "moves" not in f.refine  # gradient steps alone
        assert f.predicted.index.tolist() == f.kept.index.tolist() == c.kept.index.tolist()
        assert f.kept.ancestors == c.kept.ancestors and f.existing.index.tolist() == r.existing.index.tolist()
        np.testing.assert_array_equal(f.predicted.translation, c.kept.translation)
        # never worse than the network's cuboids on the refinement's objective (a shape made worse keeps its start)
        assert f.refine["steps"] == 10 and f.refine["loss_after"] <= f.refine["loss_before"]
        if f.refine["kept_start"]:
            np.testing.assert_array_equal(f.kept.translation, c.kept.translation)
        # the refined cuboids sit in their slots of the unmerged prediction
        slot = {int(i): k for k, i in enumerate(f.active.index)}
        for k, i in enumerate(f.kept.index):
            np.testing.assert_allclose(f.active.translation[slot[int(i)]], f.kept.translation[k])


def test_abstract_and_evaluate_commands_refine(tmp_path):
    import json

    from fine2coarse.cli import main
    from fine2coarse.evaluate import evaluate

    ckpt, data = str(SAMPLES / "checkpoints" / "chair.pt"), str(SAMPLES / "shapes")
    out = tmp_path / "abs"
    common = ["abstract", "--checkpoint", ckpt, data, "--out", str(out), "--split", "test", "--category", "chair",
              "--no-progress"]
    assert main(common) == 0
    files = sorted(out.rglob("*.json"))
    plain = {f: CuboidSet.load_json(f) for f in files}
    assert all("surplus_discarded" in json.loads(f.read_text()) for f in files)
    # a rerun with --refine redoes every shape (other settings): the network's cuboids keep their index and
    # ancestors, a cuboid the structure moves placed takes a fresh index from kappa_max on
    assert main(common + ["--refine", "5"]) == 0
    kappa_max = load_model(ckpt)[1].kappa_max
    for f in files:
        d = json.loads(f.read_text())
        assert d["refine"]["steps"] == 5 and np.isfinite(d["refine"]["loss_after"])
        refined = CuboidSet.load_json(f)
        placed = [int(i) for i in refined.index if i >= kappa_max]
        assert set(refined.index.tolist()) - set(placed) <= set(plain[f].index.tolist())
        assert len(placed) <= d["refine"]["moves"]["reseated"] + d["refine"]["moves"]["added"]
    table, rows = evaluate([ckpt], data, categories=["chair"], limit=2, with_baselines=False, refine_steps=5,
                           progress=False)
    assert {"f2c", "f2c_unmerged", "f2c_with_surplus", "f2c_refined", "f2c_refined_unmerged"} <= set(table["chair"])
    assert len(rows) == 2
    # evaluate --refine scores the cuboids abstract --refine wrote, shape for shape (one pipeline, one prediction)
    by_source = {json.loads(f.read_text())["source"]: f for f in files}
    ds = PreparedDataset(data)
    for rec in ds.records(split="test", category="chair")[:2]:
        shape = ds.load(rec)
        written = CuboidSet.load_json(by_source[rec["source"]])
        row = next(r for r in rows if r["source"] == rec["source"])
        got = shape_metrics(written, shape, seed=shape_seed(0, rec["source"]))
        for k in ("num", "iou", "fscore", "stray", "uncovered"):
            assert got[k] == pytest.approx(row["methods"]["f2c_refined"][k], abs=1e-9), k
        # and the JSON says how its cuboids fit the shape, as evaluate scores them
        written_structure = json.loads(by_source[rec["source"]].read_text())["structure"]
        for k in ("fscore", "precision", "recall", "stray", "uncovered"):
            assert written_structure[k] == pytest.approx(got[k], abs=1e-9), k


def test_abstract_without_a_checkpoint_takes_the_class_agnostic_network_refined(tmp_path, monkeypatch, capsys):
    import json
    import shutil

    from fine2coarse import course
    from fine2coarse.cli import main
    from fine2coarse.refine import DEFAULT_STEPS

    shipped = tmp_path / "checkpoints"
    shipped.mkdir()
    monkeypatch.setattr(course, "checkpoints_dir", lambda: shipped)
    rec = PreparedDataset(SAMPLES / "real").records(split="test", category="chair")[0]
    data = tmp_path / "one"  # a prepared dataset of one real chair
    (data / Path(rec["file"]).parent).mkdir(parents=True)
    shutil.copyfile(SAMPLES / "real" / rec["file"], data / rec["file"])
    lines = (SAMPLES / "real" / "manifest.csv").read_text().splitlines()
    (data / "manifest.csv").write_text("\n".join([lines[0]] + [x for x in lines[1:] if rec["file"] in x]) + "\n")
    # no any.pt: one line that says what to do
    assert main(["abstract", str(data), "--out", str(tmp_path / "a"), "--no-progress"]) != 0
    assert "pass --checkpoint" in capsys.readouterr().err
    shutil.copyfile(SAMPLES / "checkpoints" / "chair.pt", shipped / "any.pt")  # a stand-in for the file's role
    assert main(["abstract", str(data), "--out", str(tmp_path / "b"), "--no-progress"]) == 0
    (written,) = (tmp_path / "b").rglob("*.json")
    d = json.loads(written.read_text())
    assert d["refine"]["steps"] == DEFAULT_STEPS and "moves" in d["refine"]
    assert d["checkpoint"].endswith("any.pt")
    assert main(["abstract", str(data), "--out", str(tmp_path / "c"), "--refine", "0", "--no-progress"]) == 0
    assert "refine" not in json.loads(next((tmp_path / "c").rglob("*.json")).read_text())
