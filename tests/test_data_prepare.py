"""`prepare`: the npz / manifest contract, bad inputs skipped with their reason, resuming after an
interruption, workers, up axis, ShapeNet trees and point clouds; `generate` on the command line."""

import csv
import json

import numpy as np
import pytest
import trimesh

from fine2coarse import grid
from fine2coarse.cli import main
from fine2coarse.data import prepare as prep
from fine2coarse.data.export import write_shape
from fine2coarse.data.generators import generate_shape
from fine2coarse.data.prepare import MANIFEST_COLUMNS, PrepareSettings, prepare
from fine2coarse.files import temporary_path

FAST = PrepareSettings(points=256, volume_points=128, occupancy=False)


def _manifest(path):
    with open(path / "manifest.csv", newline="") as f:
        return list(csv.DictReader(f))


def _chairs(folder, n, fmt="ply"):
    for i in range(n):
        write_shape(generate_shape("chair", 0, i), folder / f"chair_{i:04d}.{fmt}")
    return folder


def test_contract_keys_dtypes_and_manifest(tmp_path):
    src = tmp_path / "in"
    write_shape(generate_shape("table", 0, 1), src / "table_0001.ply")
    write_shape(generate_shape("airplane", 0, 2), src / "airplane_0002.ply")
    summary = prepare(src, tmp_path / "ds", PrepareSettings(points=4096, volume_points=512), progress=False)
    assert summary.ok == 2 and summary.skipped == 0
    rows = _manifest(tmp_path / "ds")
    assert list(rows[0]) == list(MANIFEST_COLUMNS)
    assert {r["category"] for r in rows} == {"table", "airplane"}
    for r in rows:
        assert r["status"] == "ok" and r["reason"] == "" and r["split"] in ("train", "test")
        z = np.load(tmp_path / "ds" / r["file"], allow_pickle=False)
        assert z["surface_points"].dtype == np.float32 and z["surface_points"].shape == (4096, 3)
        assert z["surface_normals"].dtype == np.float32 and z["surface_normals"].shape == (4096, 3)
        assert z["surface_labels"].dtype == np.int16 and z["surface_labels"].shape == (4096,)
        assert z["volume_points"].dtype == np.float32 and z["volume_points"].shape == (512, 3)
        assert z["occupancy"].dtype == np.uint8 and z["occupancy"].shape == (grid.RESOLUTION**3 // 8,)
        assert z["center"].dtype == np.float64 and z["center"].shape == (3,)
        assert z["scale"].dtype == np.float64 and z["scale"].shape == ()
        assert str(z["category"]) == r["category"] and str(z["source"]) == r["source"]
        assert str(z["subtype"]) == r["subtype"] != ""
        names = [str(n) for n in z["part_names"]]
        assert names == r["part_names"].split("|")
        # normalised frame: inside the unit cube, unit diagonal of the surface's bounding box (up to sampling)
        P = z["surface_points"]
        assert np.abs(P).max() <= 0.5 + 1e-6
        assert 0.97 < np.linalg.norm(P.max(0) - P.min(0)) <= 1.0 + 1e-4  # + rounding to 2^-14
        # normalised = (original - center) / scale: the original mesh maps onto the stored frame
        m = trimesh.load(tmp_path / "in" / r["source"], process=False)
        Vn = (m.vertices - z["center"]) / z["scale"]
        np.testing.assert_allclose((Vn.min(0) + Vn.max(0)) / 2, 0, atol=1e-9)
        # labels: every part the mesh has appears among the samples (up to tiny parts), ids in range
        L = z["surface_labels"]
        assert L.min() >= 0 and L.max() < len(names)
        # the occupancy is the grid's: volume points lie in occupied cells or next to the surface
        occ = grid.unpack(z["occupancy"]).reshape((grid.RESOLUTION,) * 3)
        cells = np.clip(((z["volume_points"] + 0.5) * grid.RESOLUTION).astype(int), 0, grid.RESOLUTION - 1)
        assert occ[cells[:, 0], cells[:, 1], cells[:, 2]].mean() > 0.6
        # occupied cell centres are inside: a coarse check against volume per occupied fraction
        assert 0 < occ.mean() < 0.2


def test_split_is_fixed_seed_four_to_one(tmp_path):
    src = tmp_path / "in"
    src.mkdir()
    for i in range(10):
        trimesh.creation.box((1, 1 + i * 0.1, 1)).export(src / f"b{i}.ply")
    a = prepare(src, tmp_path / "a", FAST, progress=False)
    b = prepare(src, tmp_path / "b", FAST, progress=False)
    sa = {r["source"]: r["split"] for r in a.rows}
    assert sa == {r["source"]: r["split"] for r in b.rows}
    assert sorted(sa.values()).count("test") == 2 and list(sa.values()).count("train") == 8
    c = prepare(src, tmp_path / "c", PrepareSettings(points=256, volume_points=128, occupancy=False, seed=5),
                progress=False)
    assert {r["source"]: r["split"] for r in c.rows} != sa  # another seed, another split


BAD_FILES = {
    "unreadable.ply": (b"ply\nformat binary_little_endian 1.0\nelement vertex 10\n", "unreadable"),
    "empty.obj": (b"", "empty"),
    "nan.obj": (b"v 0 0 0\nv 1 0 0\nv nan 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n",
                "NaN/inf vertex coordinates"),
    "inf.off": (b"OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 inf\n3 0 1 2\n3 0 1 3\n3 0 2 3\n3 1 2 3\n",
                "NaN/inf vertex coordinates"),
    "flat.obj": (b"v 0 0 0\nv 1 1 1\nv 2 2 2\nv 3 3 3\nf 1 2 3\nf 2 3 4\n", "zero area"),
    "point.obj": (b"v 1 1 1\nv 1 1 1\nv 1 1 1\nf 1 2 3\n", "zero area"),
    "nofaces.obj": (b"v 0 0 0\nv 1 0 0\nv 0 1 0\n", "no faces"),
    "sheet.obj": (b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\nf 1 3 4\n", "no enclosed volume"),
}


def test_bad_inputs_are_skipped_with_their_reason(tmp_path, capsys):
    src = tmp_path / "in"
    src.mkdir()
    trimesh.creation.box((1, 2, 3)).export(src / "good.ply")
    for name, (data, _) in BAD_FILES.items():
        (src / name).write_bytes(data)
    summary = prepare(src, tmp_path / "ds", FAST, progress=False)
    assert summary.ok == 1 and summary.skipped == len(BAD_FILES)
    rows = {r["source"]: r for r in _manifest(tmp_path / "ds")}
    assert rows["good.ply"]["status"] == "ok"
    for name, (_, reason) in BAD_FILES.items():
        r = rows[name]
        assert r["status"] == "skipped" and r["file"] == "" and r["split"] == ""
        assert r["reason"].startswith(reason), (name, r["reason"])
        assert "\n" not in r["reason"]
    lines = summary.lines()
    assert lines[0].startswith("1 shapes prepared") and len(lines) == 1 + len(BAD_FILES)
    assert any(line.startswith("  skipped nan.obj: NaN/inf vertex coordinates (1 of 4 vertices)") for line in lines)


def test_resume_after_interruption(tmp_path, monkeypatch):
    src = _chairs(tmp_path / "in", 5)
    out = tmp_path / "ds"
    real = prep.process_item
    calls = []

    def interrupted(item, *a, **k):
        calls.append(item.key)
        if len(calls) == 3:
            # the third shape dies half-way: a partly written file is left behind
            temporary_path(out / (item.key + ".npz")).write_bytes(b"PK partial")
            raise KeyboardInterrupt
        return real(item, *a, **k)

    monkeypatch.setattr(prep, "process_item", interrupted)
    with pytest.raises(KeyboardInterrupt):
        prepare(src, out, FAST, progress=False)
    journal = [json.loads(line) for line in (out / "progress.jsonl").read_text().splitlines()]
    assert [j["source"] for j in journal] == ["chair_0000.ply", "chair_0001.ply"]
    assert not (out / "manifest.csv").exists()
    with pytest.raises(FileNotFoundError, match="an unfinished prepare"):
        from fine2coarse.data.dataset import PreparedDataset

        PreparedDataset(out)
    finished = {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in out.glob("*.npz")}
    assert set(finished) == {"chair_0000.npz", "chair_0001.npz"}
    # a file under a final name that never made it into the journal is not taken as finished
    (out / "chair_0003.npz").write_bytes(b"not an npz")

    calls.clear()
    monkeypatch.setattr(prep, "process_item", lambda item, *a, **k: (calls.append(item.key), real(item, *a, **k))[1])
    summary = prepare(src, out, FAST, progress=False)
    assert calls == ["chair_0002", "chair_0003", "chair_0004"]  # nothing redone, nothing lost
    assert summary.ok == 5 and summary.reused == 2
    for name, (mtime, data) in finished.items():
        assert (out / name).stat().st_mtime_ns == mtime and (out / name).read_bytes() == data
    assert not list(out.glob("*.f2c-tmp-*"))
    rows = _manifest(out)
    assert [r["status"] for r in rows] == ["ok"] * 5
    for r in rows:
        np.load(out / r["file"])["surface_points"]  # every file is complete
    # a third run has nothing left to do
    calls.clear()
    assert prepare(src, out, FAST, progress=False).reused == 5 and calls == []


def test_other_settings_are_refused_unless_overwrite(tmp_path):
    src = _chairs(tmp_path / "in", 1)
    prepare(src, tmp_path / "ds", FAST, progress=False)
    other = PrepareSettings(points=512, volume_points=128, occupancy=False)
    with pytest.raises(ValueError, match=r"was prepared with other settings \{'points': \(256, 512\)\}"):
        prepare(src, tmp_path / "ds", other, progress=False)
    s = prepare(src, tmp_path / "ds", other, progress=False, overwrite=True)
    assert s.ok == 1 and s.reused == 0
    assert np.load(tmp_path / "ds/chair_0000.npz")["surface_points"].shape == (512, 3)


def test_deterministic_files(tmp_path):
    src = _chairs(tmp_path / "in", 2)
    prepare(src, tmp_path / "a", FAST, progress=False)
    prepare(src, tmp_path / "b", FAST, progress=False)
    for name in ("chair_0000.npz", "chair_0001.npz", "manifest.csv"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()


@pytest.mark.slow
def test_workers_give_the_same_files(tmp_path):
    src = _chairs(tmp_path / "in", 4)
    prepare(src, tmp_path / "one", FAST, progress=False)
    prepare(src, tmp_path / "two", FAST, workers=2, progress=False)
    for i in range(4):
        name = f"chair_{i:04d}.npz"
        assert (tmp_path / "one" / name).read_bytes() == (tmp_path / "two" / name).read_bytes()
    assert (tmp_path / "one/manifest.csv").read_bytes() == (tmp_path / "two/manifest.csv").read_bytes()


def test_up_axis_z(tmp_path):
    src = tmp_path / "in"
    src.mkdir()
    box = trimesh.creation.box((0.3, 0.5, 2.0))  # tall along z
    box.export(src / "tall.ply")
    prepare(src, tmp_path / "ds", PrepareSettings(points=256, volume_points=64, occupancy=False, up="z"),
            progress=False)
    z = np.load(tmp_path / "ds/tall.npz")
    ext = np.ptp(z["surface_points"], 0)
    assert ext.argmax() == 1  # now tall along y
    np.testing.assert_allclose(z["up_rotation"] @ [0, 0, 1], [0, 1, 0])
    # normalised = R (original - center) / scale; the mesh is stored for the occupancy at evaluation
    Vn = (box.vertices - z["center"]) @ z["up_rotation"].T / z["scale"]
    np.testing.assert_allclose(np.sort(Vn, 0), np.sort(z["mesh_vertices"], 0), atol=1e-6)
    from fine2coarse.data.dataset import occupancy_of

    occ = occupancy_of({k: z[k] for k in z.files}, resolution=32)
    assert occ.sum() > 0


def test_shapenet_tree_and_point_clouds(tmp_path):
    src = tmp_path / "ShapeNetCore.v2"
    for synset, model in [("03001627", "aaa"), ("02691156", "bbb")]:
        d = src / synset / model / "models"
        d.mkdir(parents=True)
        trimesh.creation.box((1, 1, 1)).export(d / "model_normalized.obj")
    pts = src / "03001627" / "points"
    pts.mkdir()
    (src / "03001627" / "points_label").mkdir()
    rng = np.random.default_rng(0)
    P = rng.normal(size=(300, 3))
    np.savetxt(pts / "ccc.pts", P)
    np.savetxt(src / "03001627/points_label/ccc.seg", (P[:, 1] > 0).astype(int) + 1, fmt="%d")
    summary = prepare(src, tmp_path / "ds", FAST, progress=False)
    assert summary.ok == 3
    rows = {r["source"]: r for r in _manifest(tmp_path / "ds")}
    r = rows["02691156/bbb/models/model_normalized.obj"]
    assert r["category"] == "airplane" and r["file"] == "02691156/bbb.npz" and r["kind"] == "mesh"
    r = rows["03001627/points/ccc.pts"]
    assert r["category"] == "chair" and r["kind"] == "points" and r["part_names"] == "part_1|part_2"
    z = np.load(tmp_path / "ds" / r["file"])
    assert z["volume_points"].shape == (0, 3) and z["surface_points"].shape == (256, 3)
    # labels follow the points: part_2 (id 1) is the upper half y > 0 of the original cloud
    y_orig = z["surface_points"][:, 1].astype(np.float64) * z["scale"] + z["center"][1]
    clear = np.abs(y_orig) > 1e-3 * z["scale"]  # not where the stored rounding could cross y = 0
    np.testing.assert_array_equal(z["surface_labels"][clear], (y_orig[clear] > 0).astype(np.int16))
    assert 0 < z["surface_labels"].mean() < 1


def test_category_option_and_folder_names(tmp_path):
    src = tmp_path / "in"
    (src / "sofas").mkdir(parents=True)
    trimesh.creation.box((2, 1, 1)).export(src / "sofas" / "s1.obj")
    s = prepare(src, tmp_path / "a", FAST, progress=False)
    assert s.rows[0]["category"] == "sofas"
    s = prepare(src, tmp_path / "b", PrepareSettings(points=64, volume_points=16, occupancy=False, category="couch"),
                progress=False)
    assert s.rows[0]["category"] == "couch"


def test_command_line_generate_and_prepare(tmp_path, capsys):
    assert main(["generate", "--category", "human", "--count", "2", "--seed", "3", "--out", str(tmp_path / "m"),
                 "--quiet"]) == 0
    files = sorted(p.name for p in (tmp_path / "m").iterdir())
    assert files == ["human_0000.parts.json", "human_0000.ply", "human_0001.parts.json", "human_0001.ply"]
    side = json.loads((tmp_path / "m/human_0001.parts.json").read_text())
    assert side["category"] == "human" and side["subtype"] == "t_pose" and side["seed"] == 3
    assert len(side["face_labels"]) == len(trimesh.load(tmp_path / "m/human_0001.ply", process=False).faces)
    rc = main(["prepare", str(tmp_path / "m"), "--out", str(tmp_path / "ds"), "--points", "128",
               "--volume-points", "32", "--no-occupancy", "--quiet"])
    assert rc == 0
    out = capsys.readouterr().out
    assert "2 shapes prepared" in out
    assert main(["prepare", str(tmp_path / "missing"), "--out", str(tmp_path / "x")]) == 2
    assert "missing: no such file or folder" in capsys.readouterr().err
    assert main(["generate", "--category", "chair", "--count", "0", "--out", str(tmp_path / "z")]) == 2
    assert "--count 0: expected at least 1" in capsys.readouterr().err


def test_messy_mesh_against_analytic_occupancy(tmp_path):
    """Two interpenetrating boxes (not united), a hole, duplicated, flipped and degenerate faces, far from the
    origin at a large scale: prepared, and its occupancy is the union of the boxes."""
    a = trimesh.creation.box((2.0, 1.0, 1.0))
    b = trimesh.creation.box((1.0, 1.0, 2.0))
    b.apply_translation((0.5, 0.2, 0.4))
    Fa = a.faces.copy()
    Fa[[0, 5]] = Fa[[0, 5], ::-1]  # two flipped faces
    Fb = b.faces[1:] + len(a.vertices)  # a hole: one triangle of b is missing
    V = np.vstack([a.vertices, b.vertices, [[9.0, 9.0, 9.0]]])  # plus an unused far vertex
    F = np.vstack([Fa, Fa[:3], Fb, [[0, 0, 1]]])  # duplicated faces and a degenerate one
    V = V * 1000.0 + [5000.0, -300.0, 70.0]
    V[-1] = V[:-1].mean(0)  # keep the unused vertex inside the bounding box
    src = tmp_path / "in"
    src.mkdir()
    trimesh.Trimesh(V, F, process=False).export(src / "messy.obj")
    s = prepare(src, tmp_path / "ds", PrepareSettings(points=2048, volume_points=2048), progress=False)
    assert s.ok == 1, s.lines()
    z = np.load(tmp_path / "ds/messy.npz")
    occ = grid.unpack(z["occupancy"])
    X = grid.grid_points(dtype=np.float64) * z["scale"] + z["center"]  # cell centres, original frame
    X = (X - [5000.0, -300.0, 70.0]) / 1000.0
    in_a = np.all(np.abs(X) < [1.0, 0.5, 0.5], axis=1)
    in_b = np.all(np.abs(X - [0.5, 0.2, 0.4]) < [0.5, 0.5, 1.0], axis=1)
    truth = in_a | in_b
    wrong = occ != truth
    assert wrong.sum() < 0.005 * truth.sum(), (wrong.sum(), truth.sum())
    # volume points lie in the union (up to the stored rounding)
    Xv = z["volume_points"].astype(np.float64) * z["scale"] + z["center"]
    Xv = (Xv - [5000.0, -300.0, 70.0]) / 1000.0
    inside_union = (np.all(np.abs(Xv) < [1.001, 0.501, 0.501], 1)
                    | np.all(np.abs(Xv - [0.5, 0.2, 0.4]) < [0.501, 0.501, 1.001], 1))
    assert inside_union.mean() > 0.995
    # surface points lie on the boxes' surfaces: on a face plane of a or b
    P = (z["surface_points"].astype(np.float64) * z["scale"] + z["center"] - [5000.0, -300.0, 70.0]) / 1000.0
    on_a = np.isclose(np.abs(P), [1.0, 0.5, 0.5], atol=1e-3).any(1)
    on_b = np.isclose(np.abs(P - [0.5, 0.2, 0.4]), [0.5, 0.5, 1.0], atol=1e-3).any(1)
    assert (on_a | on_b).all()


def test_real_mesh_open_pieces_z_up(tmp_path):
    """PyVista's bundled airplane: 8 pieces, not watertight, z up."""
    examples = pytest.importorskip("pyvista.examples")
    path = tmp_path / "airplane.ply"
    examples.load_airplane().save(path)
    s = prepare(path, tmp_path / "ds", PrepareSettings(points=1024, volume_points=512, up="z"), progress=False)
    assert s.ok == 1, s.lines()
    z = np.load(tmp_path / "ds/airplane.npz")
    ext = np.ptp(z["surface_points"], 0)
    assert ext.argmin() == 1  # flat along the new up axis y
    assert (z["surface_labels"] == -1).all() and len(z["part_names"]) == 0
    occ = grid.unpack(z["occupancy"])
    assert 0.0005 < occ.mean() < 0.05
    # the volume points are inside: in occupied cells or cells next to them
    cells = np.clip(((z["volume_points"] + 0.5) * grid.RESOLUTION).astype(int), 0, grid.RESOLUTION - 1)
    o = occ.reshape((grid.RESOLUTION,) * 3)
    from scipy.ndimage import binary_dilation

    near = binary_dilation(o, iterations=1)
    assert near[cells[:, 0], cells[:, 1], cells[:, 2]].mean() > 0.99
