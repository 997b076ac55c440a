"""The reconstruction table, the baselines and the `abstract` / `evaluate` commands, on union-of-boxes
shapes whose exact abstraction is known, and end to end with a smoke-trained checkpoint."""

import json
from pathlib import Path

import numpy as np
import pytest
from common import identity_quaternions, table_shape, write_prepared
from synthetic_shapes import SyntheticTables

from fine2coarse.baselines import kmeans_obb, single_box
from fine2coarse.cli import main
from fine2coarse.config import preset
from fine2coarse.cuboids import CuboidSet
from fine2coarse.evaluate import SWEEP, aggregate, score_shape, sweep_key
from fine2coarse.tables import check_against_kmeans, format_table

TABLE_KEYS = {"num", "cd", "iou", "fscore", "precision", "recall", "stray", "uncovered", "stray_shapes"}


def boxes_set(t, s, gamma=None):
    M = len(t)
    return CuboidSet(identity_quaternions(M), t, s, np.ones(M) if gamma is None else gamma, np.arange(M))


# -------------------------------------------------------------------------------------------------
def test_exact_boxes_score_perfectly_and_the_table_has_the_documented_layout():
    shape, exact = table_shape(0)
    cfg = preset("smoke")
    # a 'prediction' = the exact parts plus a non-existing cuboid
    pred = CuboidSet(
        identity_quaternions(6), np.r_[exact.translation, [[0.4, 0.4, 0.4]]],
        np.r_[exact.half_size, [[0.05, 0.05, 0.05]]], np.r_[np.ones(5), 0.2], np.arange(6),
    )
    methods = score_shape(shape, pred, cfg, "table", seed=0, merge_threshold=9.0)
    assert methods["f2c_unmerged"]["num"] == 5
    assert methods["f2c_unmerged"]["iou"] == 1.0
    assert methods["f2c_unmerged"]["cd"] < 0.02  # 2048 vs 2048 points: the sampling floor
    assert set(methods["merge_sweep"]) == {sweep_key(t) for t in SWEEP} == {"1.0", "1.1", "1.2", "1.3", "1.4", "1.5"}
    # the same-count k-means baseline has as many boxes as f2c kept on this shape (5), kmeans_obb κ_min (3)
    assert methods["kmeans_obb_same_num"]["num"] == methods["f2c"]["num"] == 5 != methods["kmeans_obb"]["num"]
    table = aggregate([{"category": "table", "source": "a", "methods": methods}])
    assert set(table) == {"table"}
    assert set(table["table"]) == {"f2c", "f2c_unmerged", "single_box", "kmeans_obb", "kmeans_obb_same_num",
                                   "merge_sweep"}
    for m in ("f2c", "f2c_unmerged", "single_box", "kmeans_obb", "kmeans_obb_same_num"):
        assert set(table["table"][m]) == TABLE_KEYS and 0 <= table["table"][m]["iou"] <= 1
    exact_row = methods["f2c_unmerged"]  # the exact parts: all of the surface near them, nothing stray
    assert exact_row["stray"] == 0 and exact_row["uncovered"] == 0.0 and exact_row["fscore"] > 0.95
    text = format_table(table)
    assert "Num" in text and "IoU%" in text and "w/o" in text and "1.5" in text


def test_merge_sweep_counts_fall_with_the_threshold():
    shape, exact = table_shape(1)
    # split the top into two touching halves: merging at θ <= ~1.05 reunites them
    t, s = exact.translation.copy(), exact.half_size.copy()
    top_t, top_s = t[0], s[0]
    halves_t = [top_t - [top_s[0] / 2, 0, 0], top_t + [top_s[0] / 2, 0, 0]]
    halves_s = [top_s * [0.5, 1, 1]] * 2
    pred = boxes_set(np.r_[halves_t, t[1:]], np.r_[halves_s, s[1:]])
    methods = score_shape(shape, pred, preset("smoke"), "table", seed=0, with_baselines=False)
    sweep = methods["merge_sweep"]
    assert sweep["1.0"]["num"] <= 5 < sweep["1.5"]["num"] == 6
    assert [sweep[k]["num"] for k in sorted(sweep)] == sorted(sweep[k]["num"] for k in sorted(sweep))
    assert methods["f2c_unmerged"]["num"] == 6


def test_baselines_on_a_box_and_on_a_table():
    shape, exact = table_shape(2)
    one = single_box(shape)
    assert len(one) == 1
    # the single box bounds all surface points
    lo, hi = shape["surface_points"].min(0), shape["surface_points"].max(0)
    box = one.translation[0], one.half_size[0]
    assert np.all(np.sort(2 * box[1]) >= np.sort(hi - lo) - 1e-6)
    km = kmeans_obb(shape, 5, seed=0)
    assert len(km) == 5
    assert kmeans_obb(shape, 5, seed=0).translation.tolist() == km.translation.tolist()  # seeded
    from fine2coarse.metrics import shape_metrics

    m1, m5 = shape_metrics(one, shape), shape_metrics(km, shape)
    assert m5["iou"] > m1["iou"]  # five clusters fit a table better than one box
    with pytest.raises(ValueError, match="surface_points"):
        single_box({"source": "bad.npz"})


def test_check_against_kmeans_reports_both_outcomes():
    win = {"f2c": {"num": 5, "cd": 0.02, "iou": 0.6}, "kmeans_obb": {"num": 7, "cd": 0.03, "iou": 0.5}}
    lose = {"f2c": {"num": 8, "cd": 0.02, "iou": 0.6}, "kmeans_obb": {"num": 7, "cd": 0.03, "iou": 0.5}}
    lines = check_against_kmeans({"a": win, "b": lose})
    assert "a: f2c beats" in lines[0] and "b: f2c does NOT beat" in lines[1]


# -------------------------------------------------------------------------------------------------
# End to end with a smoke-trained checkpoint
@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    pytest.importorskip("fine2coarse.data.dataset", reason="the prepared-dataset reader is not available")
    from fine2coarse.train import train

    root = tmp_path_factory.mktemp("e2e")
    data = write_prepared(root / "data")
    cfg = preset("smoke").replace(kappa_min=3, epochs=3)
    train(cfg, root / "f2c", dataset=SyntheticTables(8, cfg.num_points, cfg.num_volume_points), category="table",
          progress=False)
    fixed = cfg.replace(schedule="constant")
    train(fixed, root / "fixed", dataset=SyntheticTables(8, cfg.num_points, cfg.num_volume_points), category="table",
          progress=False)
    return root, data


@pytest.mark.slow
def test_evaluate_command_writes_the_table_and_resumes(trained, capsys):
    root, data = trained
    out = root / "metrics.json"
    args = ["evaluate", "--checkpoint", str(root / "f2c/checkpoint.pt"), "--data", str(data), "--split", "test",
            "--out", str(out), "--baselines", "--no-progress"]
    assert main(args) == 0
    printed = capsys.readouterr().out
    table = json.loads(out.read_text())
    assert set(table) == {"table"}
    entry = table["table"]
    # the fixed-count checkpoint beside the run folder is found (schedule=constant, same category)
    assert {"f2c", "f2c_unmerged", "single_box", "kmeans_obb", "fixed_count", "merge_sweep"} <= set(entry)
    assert set(entry["merge_sweep"]) == {"1.0", "1.1", "1.2", "1.3", "1.4", "1.5"}
    for m, v in entry.items():
        values = v.values() if m == "merge_sweep" else [v]
        for x in values:
            assert set(x) == TABLE_KEYS and 0 <= x["iou"] <= 1 and x["cd"] > 0
    assert entry["single_box"]["num"] == 1 and entry["kmeans_obb"]["num"] == 3
    assert "kmeans_obb" in printed and "merge sweep" in printed
    rows = out.with_suffix(".per_shape.jsonl").read_text().splitlines()
    assert len(rows) == 1 + 3
    # same run again: every shape comes from the per-shape file and the table is identical (seeded)
    assert main(args) == 0
    assert json.loads(out.read_text()) == table
    # a fresh run with no resume file gives the same numbers: evaluation is deterministic
    out2 = root / "again.json"
    assert main(args[:-4] + ["--out", str(out2), "--baselines", "--no-progress"]) == 0
    assert json.loads(out2.read_text()) == table
    # a folder of checkpoints: the half-cos one is f2c, the constant-schedule one fixed_count
    out3 = root / "folder.json"
    assert main(["evaluate", "--checkpoint", str(root), "--data", str(data), "--out", str(out3), "--baselines",
                 "--no-progress"]) == 0
    assert json.loads(out3.read_text()) == table


@pytest.mark.slow
def test_split_all_scores_every_shape_once(trained):
    root, data = trained
    tables, counts = {}, {}
    for split in ("train", "test", "all"):
        out = root / f"split_{split}.json"
        assert main(["evaluate", "--checkpoint", str(root / "f2c/checkpoint.pt"), "--data", str(data), "--split",
                     split, "--out", str(out), "--no-progress"]) == 0
        tables[split] = json.loads(out.read_text())["table"]
        counts[split] = len(out.with_suffix(".per_shape.jsonl").read_text().splitlines()) - 1
    assert counts["all"] == counts["train"] + counts["test"] and counts["train"] > 0 < counts["test"]
    for metric in ("num", "cd", "iou"):  # every shape once: the shape-weighted mean of the two splits
        pooled = sum(counts[s] * tables[s]["f2c"][metric] for s in ("train", "test")) / counts["all"]
        assert tables["all"]["f2c"][metric] == pytest.approx(pooled, rel=1e-9)
    with pytest.raises(ValueError, match="'every'"):
        from fine2coarse.evaluate import evaluate

        evaluate([root / "f2c/checkpoint.pt"], data, split="every", progress=False)


@pytest.mark.slow
def test_abstract_command_json_round_trips_and_writes_meshes(trained):
    import trimesh

    from fine2coarse.abstraction import keep_at_least_one
    from fine2coarse.checkpoints import load_model
    from fine2coarse.data.dataset import PreparedDataset
    from fine2coarse.inference import fit_point_count, predict_cuboid_sets
    from fine2coarse.merge import merge_cuboids
    from fine2coarse.metrics import shape_seed

    root, data = trained
    ckpt = root / "f2c/checkpoint.pt"
    out = root / "abstract"
    assert main(["abstract", "--checkpoint", str(ckpt), str(data), "--out", str(out), "--split", "test",
                 "--format", "json,obj,ply,glb", "--merge-threshold", "1.0", "--no-progress"]) == 0
    files = sorted(out.rglob("*.json"))
    assert len(files) == 3
    # the JSON holds exactly the merged cuboids that the library computes for the same shape
    model, cfg, _ = load_model(ckpt)
    ds = PreparedDataset(data)
    rec = ds.records(split="test")[0]
    shape = ds.load(rec)
    pts = fit_point_count(shape["surface_points"], cfg.num_points, shape_seed(0, str(shape["source"])))
    (cs,) = predict_cuboid_sets(model, [pts], sources=[str(shape["source"])], centers=[shape["center"]],
                                scales=[float(shape["scale"])])
    expected = merge_cuboids(keep_at_least_one(cs)[0], 1.0, cfg.eps_size)
    path = out / Path(rec["file"]).with_suffix(".json")
    got = CuboidSet.load_json(path)
    np.testing.assert_allclose(got.translation, expected.translation, atol=1e-12)
    np.testing.assert_allclose(got.half_size, expected.half_size, atol=1e-12)
    np.testing.assert_allclose(got.rotation, expected.rotation, atol=1e-12)
    assert got.ancestors == expected.ancestors and got.index.tolist() == expected.index.tolist()
    d = json.loads(path.read_text())
    assert set(d) >= {"source", "cuboids", "normalization"} and d["frame"] == "normalised"
    assert set(d["cuboids"][0]) == {"rotation", "translation", "half_size", "existence", "index", "ancestors"}
    for fmt in ("obj", "ply", "glb"):
        mesh = trimesh.load(path.with_suffix(f".{fmt}"), force="mesh")
        assert len(mesh.faces) == 12 * len(got)
    # --frame original maps back: original = normalised * scale + center
    out2 = root / "abstract_original"
    assert main(["abstract", "--checkpoint", str(ckpt), str(data), "--out", str(out2), "--split", "test",
                 "--frame", "original", "--merge-threshold", "1.0", "--no-progress"]) == 0
    orig = CuboidSet.load_json(out2 / path.relative_to(out))
    np.testing.assert_allclose(orig.translation, got.translation * got.scale + got.center, atol=1e-12)
    np.testing.assert_allclose(orig.half_size, got.half_size * got.scale, atol=1e-12)


def test_abstract_and_evaluate_name_bad_inputs(tmp_path, capsys):
    assert main(["abstract", "--checkpoint", str(tmp_path / "none.pt"), str(tmp_path), "--out", str(tmp_path)]) == 2
    assert "none.pt" in capsys.readouterr().err
    assert main(["evaluate", "--checkpoint", str(tmp_path / "none.pt"), "--data", str(tmp_path)]) == 2
    assert "none.pt" in capsys.readouterr().err
    from fine2coarse.outputs import parse_formats

    with pytest.raises(ValueError, match="json,obj,ply,glb"):
        parse_formats("json,stl")
    assert parse_formats("obj") == ["json", "obj"]


@pytest.mark.slow
def test_abstract_command_on_mesh_files_and_folders(trained, tmp_path):
    import trimesh

    root, _ = trained
    ckpt = root / "f2c/checkpoint.pt"
    meshes = tmp_path / "meshes"
    (meshes / "sub").mkdir(parents=True)
    a = trimesh.creation.box(extents=[2.0, 1.0, 0.5])
    a.apply_translation([10.0, -3.0, 1.0])
    a.export(meshes / "box.obj")
    trimesh.creation.cylinder(radius=0.3, height=2.0).export(meshes / "sub" / "cyl.ply")
    (meshes / "notes.txt").write_text("not a mesh")
    out = tmp_path / "out"
    assert main(["abstract", "--checkpoint", str(ckpt), str(meshes), "--out", str(out), "--no-progress"]) == 0
    assert sorted(p.relative_to(out).as_posix() for p in out.rglob("*.json")) == ["box.json", "sub/cyl.json"]
    d = json.loads((out / "box.json").read_text())
    # normalised = (original - center) / scale with the bounding-box centre and diagonal of the mesh
    np.testing.assert_allclose(d["normalization"]["center"], [10.0, -3.0, 1.0], atol=1e-9)
    assert d["normalization"]["scale"] == pytest.approx(np.linalg.norm([2.0, 1.0, 0.5]), rel=1e-9)
    # one mesh file, in the input's own frame: the cuboid centres come back near the mesh
    single = tmp_path / "single"
    assert main(["abstract", "--checkpoint", str(ckpt), str(meshes / "box.obj"), "--out", str(single),
                 "--frame", "original", "--format", "glb", "--no-progress"]) == 0
    orig = CuboidSet.load_json(single / "box.json")
    assert np.all(np.abs(orig.translation - [10.0, -3.0, 1.0]) < 1.5)
    assert (single / "box.glb").is_file()
    # resume: a second run skips the shapes already written
    mtime = (out / "box.json").stat().st_mtime_ns
    assert main(["abstract", "--checkpoint", str(ckpt), str(meshes), "--out", str(out), "--no-progress"]) == 0
    assert (out / "box.json").stat().st_mtime_ns == mtime


def test_cuboids_go_back_to_a_z_up_input_frame():
    from fine2coarse.data.normalize import apply_normalization, invert_normalization, up_rotation
    from fine2coarse.geometry import corners

    rng = np.random.default_rng(0)
    q = rng.normal(size=(3, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    center, scale, R = np.array([1.0, -2.0, 3.0]), 2.5, up_rotation("z")
    cs = CuboidSet.from_boxes(rng.uniform(-0.3, 0.3, (3, 3)), rng.uniform(0.02, 0.1, (3, 3)), q, center=center,
                              scale=scale, up_rotation=R)
    back = cs.in_original_frame()  # the set carries its frame
    assert back.has_up_rotation is False and back.scale == 1.0 and not back.center.any()
    # the frame survives JSON (inside "normalization"); a file without it loads with R_up = identity
    again = CuboidSet.from_dict(cs.to_dict())
    np.testing.assert_array_equal(again.up_rotation, R)
    np.testing.assert_array_equal(again.in_original_frame().translation, back.translation)
    old = cs.to_dict()
    del old["normalization"]["up_rotation"]
    assert not CuboidSet.from_dict(old).has_up_rotation
    old["up_rotation"] = R.tolist()  # where `abstract` used to write it
    np.testing.assert_array_equal(CuboidSet.from_dict(old).up_rotation, R)
    # the corners in the input frame are the normalised corners mapped back
    c_norm = corners(*cs.tensors())[0].reshape(-1, 3).numpy()
    c_back = corners(*back.tensors())[0].reshape(-1, 3).numpy()
    np.testing.assert_allclose(c_back, invert_normalization(c_norm, center, scale, R), atol=1e-12)
    np.testing.assert_allclose(apply_normalization(c_back, center, scale, R), c_norm, atol=1e-12)
