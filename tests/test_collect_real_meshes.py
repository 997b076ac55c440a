"""scripts/collect_real_meshes.py's part labels of the TOSCA bodies: the T-pose rules against the exact labels
of the procedural T-pose humans, and the carry-over of pose 0's labels to the other poses by vertex index."""

import csv
import importlib.util
from pathlib import Path

import numpy as np
import pytest
import trimesh

from fine2coarse.data.generators import SUBTYPES, generate_shape
from fine2coarse.data.labels import read_sidecar, sidecar_path

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def collect():
    spec = importlib.util.spec_from_file_location("collect_real_meshes", ROOT / "scripts" / "collect_real_meshes.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _t_poses(count):
    k, pos = len(SUBTYPES["human"]), SUBTYPES["human"].index("t_pose")
    return [generate_shape("human", 0, pos + j * k) for j in range(count)]


def test_t_pose_rules_match_the_exact_labels_of_procedural_t_poses(collect):
    assert collect.HUMAN_PARTS == ("head", "torso", "arm", "leg")
    for s in _t_poses(3):
        mesh = trimesh.Trimesh(s.vertices, s.faces, process=False)
        points, face = trimesh.sample.sample_surface(mesh, 20000, seed=0)
        truth, got = s.face_labels[face], collect.t_pose_labels(np.asarray(points))
        assert (got == truth).mean() > 0.85, s.index  # measured 0.90-0.92
        for part in range(4):  # every part mostly found (measured: arms 0.75-0.88, the rest 0.86-1.0)
            assert ((got == part) & (truth == part)).sum() > 0.7 * (truth == part).sum(), (s.index, part)


def test_face_labels_take_the_majority_of_their_vertices(collect):
    vertex = np.array([0, 0, 2, 3, 3, 1])
    F = np.array([[0, 1, 2], [2, 3, 4], [0, 2, 5], [1, 3, 5]])
    assert collect.face_labels(vertex, F).tolist() == [0, 3, 0, 0]  # ties: the lowest id


def test_tosca_labels_carry_over_by_vertex_index_and_skip_other_triangles(collect, tmp_path, capsys):
    s = _t_poses(1)[0]
    V, F = trimesh.remesh.subdivide_to_size(s.vertices, s.faces, max_edge=0.03)  # vertices everywhere, like a scan
    trimesh.Trimesh(V, F, process=False).export(tmp_path / "tosca_bob0.obj")
    # pose 1: the same vertices moved (lying down) and some faces wound the other way, as in TOSCA's files
    R = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
    F1 = F.copy()
    F1[::3] = F1[::3, ::-1]
    trimesh.Trimesh(V @ R.T, F1, process=False).export(tmp_path / "tosca_bob1.obj")
    # pose 2: the faces in another order; pose 3: the vertices renumbered (no correspondence); pose 4: a face fewer
    order = np.random.default_rng(0).permutation(len(F))
    trimesh.Trimesh(V, F[order], process=False).export(tmp_path / "tosca_bob2.obj")
    perm = np.random.default_rng(1).permutation(len(V))
    inverse = np.argsort(perm)
    trimesh.Trimesh(V[perm], inverse[F], process=False).export(tmp_path / "tosca_bob3.obj")
    trimesh.Trimesh(V, F[:-1], process=False).export(tmp_path / "tosca_bob4.obj")
    assert collect.write_tosca_labels(tmp_path) == 3
    out = capsys.readouterr().out
    assert "skip tosca_bob3.obj" in out and "skip tosca_bob4.obj" in out
    assert not sidecar_path(tmp_path / "tosca_bob3.obj").exists()
    a = read_sidecar(sidecar_path(tmp_path / "tosca_bob0.obj"), num_faces=len(F))
    b = read_sidecar(sidecar_path(tmp_path / "tosca_bob1.obj"), num_faces=len(F))
    assert a["part_names"] == list(collect.HUMAN_PARTS) and a["category"] == "human"
    assert np.array_equal(a["face_labels"], b["face_labels"])  # the lying pose keeps pose 0's labels
    c = read_sidecar(sidecar_path(tmp_path / "tosca_bob2.obj"), num_faces=len(F))
    assert np.array_equal(c["face_labels"], a["face_labels"][order])
    expected = collect.face_labels(collect.t_pose_labels(V), F)
    assert np.array_equal(a["face_labels"], expected)
    assert set(np.unique(expected).tolist()) == {0, 1, 2, 3}


def test_a_template_without_a_waist_is_skipped_in_one_line(collect, tmp_path, capsys):
    box = trimesh.creation.box()  # 8 corners: no vertex at 0.55-0.65 of the height
    box.export(tmp_path / "tosca_cube0.obj")
    assert collect.write_tosca_labels(tmp_path) == 0
    assert "skip cube: tosca_cube0.obj: no vertex at the waist" in capsys.readouterr().out


RESERVED = ("sweet home", "sweethome", "flightgear", "crrcsim", "anny", "cgal", "assimp")


def test_other_types_plan_eight_to_sixteen_meshes_each_from_allowed_sources(collect, tmp_path):
    roots = {k: tmp_path / k for k in collect.OTHER_SOURCES}
    items = collect.plan_other(roots, collect.ROTATIONS)
    counts = {}
    for it in items:
        counts[it["category"]] = counts.get(it["category"], 0) + 1
        assert not any(r in (it["source"] + str(it["path"])).lower() for r in RESERVED), it["path"]
        assert it["licence"] and it["redistribute"] in ("yes", "no", "yes (attribution, share-alike)")
    assert len(counts) >= 8 and all(8 <= n <= 16 for n in counts.values()), counts
    assert not set(counts) & {"chair", "table", "airplane", "human"}
    names = [(it["category"], it["name"]) for it in items]
    assert len(set(names)) == len(names)
    ufo = next(it for it in items if it["name"] == "ufo_crocodile_croc")
    assert ufo["path"] == tmp_path / "ufo" / "animals/crocodile/croc.md2"
    assert np.array_equal(ufo["rotation"], collect.QUAKE_TO_CANONICAL)


def test_other_names_keep_the_folder_only_when_the_name_alone_is_ambiguous(collect):
    assert collect.other_name("ufo", "objects/cars/golf/car1") == "ufo_golf_car1"
    assert collect.other_name("ufo", "objects/cars/jeep/jeep") == "ufo_jeep"
    assert collect.other_name("toycar", "vehicle-monster-truck") == "toycar_vehicle_monster_truck"
    assert collect.other_name("hd", "homedecor_bedroom/models/homedecor_bed_regular") == "hd_homedecor_bed_regular"


def test_other_quarters_turn_the_stated_direction_to_plus_z(collect):
    plus_z = np.array([0.0, 0, 1])
    assert collect.other_quarter("kenney_washer") == 0 and collect.other_quarter("hd_homedecor_refrigerator") == 2
    assert np.allclose(collect._turn(collect.other_quarter("hd_plasmascreen_tv")) @ [0, 0, -1.0], plus_z)
    assert np.allclose(collect._turn(collect.other_quarter("ufo_jeep")) @ [-1.0, 0, 0], plus_z)  # nose at -x
    assert np.allclose(collect._turn(collect.other_quarter("ufo_tractor")) @ [1.0, 0, 0], plus_z)  # nose at +x
    for q in range(4):
        R = collect._turn(q)
        assert np.allclose(R @ R.T, np.eye(3)) and np.isclose(np.linalg.det(R), 1.0)


def test_other_types_end_to_end_upright_front_and_licences(collect, tmp_path, monkeypatch):
    """A z-up homedecor bed (pillow at -x, as the mod's beds) comes out y up with the pillow at -z; a Kenney GLB
    keeps its frame; sources.csv has the licence read from the package's copyright file."""
    debs, room, toycar = tmp_path / "debs", tmp_path / "room", tmp_path / "toycar"
    hd = debs / "hd/usr/share/games/minetest/mods/homedecor/homedecor_bedroom/models"
    hd.mkdir(parents=True)
    mattress = trimesh.creation.box([2.0, 1.0, 0.4])  # z up: 2 long (x), 1 wide (y), 0.4 high (z)
    pillow = trimesh.creation.box([0.3, 0.6, 0.2])
    pillow.apply_translation([-0.8, 0, 0.3])
    trimesh.util.concatenate([mattress, pillow]).export(hd / "homedecor_bed_regular.obj")
    doc = debs / "hd/usr/share/doc/minetest-mod-homedecor"
    doc.mkdir(parents=True)
    (doc / "copyright").write_text("Files: *\nLicense: LGPL-3\n\nFiles: */models/*\nLicense: CC-BY-SA-4.0\n")
    kit = room / "static/models/kenney-furniture-kit"
    kit.mkdir(parents=True)
    trimesh.creation.box([0.5, 1.0, 0.3]).export(kit / "kitchenFridge.glb")
    (toycar / "public/models/vehicles").mkdir(parents=True)
    monkeypatch.setattr(collect, "OTHER_TYPES", {"bed": [("hd", "homedecor_bedroom/models/homedecor_bed_regular")],
                                                 "appliance": [("kenney", "kitchenFridge")]})
    out = tmp_path / "out"
    assert collect.main(["--debs", str(debs), "--tosca", str(tmp_path), "--room", str(room), "--toycar",
                         str(toycar), "--other", "--out", str(out)]) == 0
    bed = trimesh.load(out / "raw_other/bed/hd_homedecor_bed_regular.obj", force="mesh", process=False)
    assert np.allclose(bed.bounds[1] - bed.bounds[0], [1.0, 0.6, 2.0])  # y up, long side along z
    top = bed.vertices[bed.vertices[:, 1] > 0.25]  # the pillow
    assert top[:, 2].mean() < -0.5  # head at -z
    fridge = trimesh.load(out / "raw_other/appliance/kenney_kitchenFridge.obj", force="mesh", process=False)
    assert np.allclose(fridge.bounds[1] - fridge.bounds[0], [0.5, 1.0, 0.3])
    rows = list(csv.DictReader(open(out / "raw_other/sources.csv")))
    assert {r["name"]: r["licence"] for r in rows} == {"hd_homedecor_bed_regular": "CC-BY-SA-4.0",
                                                       "kenney_kitchenFridge": "CC0-1.0 (Kenney)"}
    assert not (out / "raw").exists()
