"""Reading meshes of every format, scenes, folders, the ShapeNet layout and .pts/.seg point clouds."""

import json

import numpy as np
import pytest
import trimesh

from fine2coarse.data import io as shape_io
from fine2coarse.data.export import write_mesh, write_shape
from fine2coarse.data.generators import generate_shape
from fine2coarse.data.io import ShapeError, discover, load_mesh, load_points, read_off
from fine2coarse.data.labels import read_sidecar, sidecar_path, write_sidecar
from fine2coarse.data.normalize import clean_mesh

BOX = trimesh.creation.box((1.0, 2.0, 3.0))


def _write_gltf(path, mesh):
    files = trimesh.Scene(mesh).export(file_type="gltf")
    for name, data in files.items():
        (path.parent / (path.name if name.endswith(".gltf") else name)).write_bytes(
            data if isinstance(data, bytes) else data.encode())


@pytest.mark.parametrize("fmt", ["obj", "off", "ply", "stl", "glb", "gltf"])
def test_each_format_reads_the_same_box(tmp_path, fmt):
    path = tmp_path / f"box.{fmt}"
    if fmt == "gltf":
        _write_gltf(path, BOX)
    else:
        BOX.export(path)
    raw = load_mesh(path)
    V, F, _ = clean_mesh(raw.vertices, raw.faces)  # STL is a triangle soup: merging gives the box back
    assert V.shape == (8, 3) and F.shape == (12, 3)
    np.testing.assert_allclose(V.min(0), [-0.5, -1, -1.5], atol=1e-6)
    np.testing.assert_allclose(V.max(0), [0.5, 1, 1.5], atol=1e-6)
    m = trimesh.Trimesh(V, F, process=False)
    assert m.is_watertight and abs(m.volume - 6.0) < 1e-6


def test_scene_is_flattened_with_node_transforms(tmp_path):
    scene = trimesh.Scene()
    scene.add_geometry(BOX, transform=trimesh.transformations.translation_matrix((5, 0, 0)))
    scene.add_geometry(trimesh.creation.box((1, 1, 1)), transform=trimesh.transformations.translation_matrix((0, 5, 0)))
    path = tmp_path / "two.glb"
    path.write_bytes(scene.export(file_type="glb"))
    raw = load_mesh(path)
    assert raw.faces.shape == (24, 3)
    np.testing.assert_allclose(raw.vertices.min(0), [-0.5, -1, -1.5], atol=1e-6)
    np.testing.assert_allclose(raw.vertices.max(0), [5.5, 5.5, 1.5], atol=1e-6)


def test_off_fallback_reader_polygons_colours_comments(tmp_path, monkeypatch):
    path = tmp_path / "poly.off"
    path.write_text(
        "OFF # a comment\n5 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n0.5 0.5 1\n"
        "4 0 1 2 3 255 0 0\n3 0 1 4 0 255 0 255\n"
    )
    V, F = read_off(path)
    assert V.shape == (5, 3)
    np.testing.assert_array_equal(F, [[0, 1, 2], [0, 2, 3], [0, 1, 4]])  # the quad fan-triangulated
    # load_mesh falls back to it when trimesh's reader fails
    import trimesh as tm

    def refuse(*a, **k):
        raise ValueError("could not broadcast input array")

    monkeypatch.setattr(tm, "load", refuse)
    raw = load_mesh(path)
    np.testing.assert_array_equal(raw.faces, F)
    path2 = tmp_path / "header.off"
    path2.write_text("OFF\n3 1\n")  # promises more than it holds
    with pytest.raises(ShapeError, match="header.off: unreadable"):
        read_off(path2)


@pytest.mark.parametrize("fmt", ["ply", "obj", "off", "glb", "stl"])
def test_sidecar_labels_survive_the_file_format(tmp_path, fmt):
    shape = generate_shape("chair", 0, 1)
    path = write_shape(shape, tmp_path / f"chair.{fmt}")
    raw = load_mesh(path)
    assert raw.category == "chair" and raw.subtype == shape.subtype and raw.part_names == shape.part_names
    np.testing.assert_array_equal(raw.labels, shape.face_labels)
    # the labels still belong to the same faces: face centroids agree in order
    c0 = shape.vertices[shape.faces].mean(1)
    c1 = raw.vertices[raw.faces].mean(1)
    np.testing.assert_allclose(c1, c0, atol=1e-5)


def test_sidecar_errors_name_the_file_and_key(tmp_path):
    side = tmp_path / "m.parts.json"
    write_sidecar(side, [0, 1, 1], ["a", "b"])
    assert read_sidecar(side)["face_labels"].tolist() == [0, 1, 1]
    with pytest.raises(ValueError, match="m.parts.json: 3 face labels for a mesh with 12 faces"):
        read_sidecar(side, num_faces=12)
    write_sidecar(side, [0, 5], ["a", "b"])
    with pytest.raises(ValueError, match=r"'face_labels' must lie in \[-1, 1\]"):
        read_sidecar(side)
    side.write_text(json.dumps({"format": "other"}))
    with pytest.raises(ValueError, match="key 'format' must be 'fine2coarse-parts/1'"):
        read_sidecar(side)
    side.write_text("{not json")
    with pytest.raises(ValueError, match="not a JSON part-label file"):
        read_sidecar(side)
    # a mesh whose sidecar does not fit is a bad input with a reason
    BOX.export(tmp_path / "m.ply")
    write_sidecar(side, [0, 1], ["a", "b"])
    with pytest.raises(ShapeError, match="2 face labels for a mesh with 12 faces"):
        load_mesh(tmp_path / "m.ply")
    assert sidecar_path(tmp_path / "m.ply") == side


def test_unreadable_empty_and_faceless_files(tmp_path):
    (tmp_path / "zero.ply").write_bytes(b"")
    with pytest.raises(ShapeError, match="zero.ply: empty"):
        load_mesh(tmp_path / "zero.ply")
    (tmp_path / "junk.ply").write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 10\n")
    with pytest.raises(ShapeError, match="junk.ply: unreadable"):
        load_mesh(tmp_path / "junk.ply")
    (tmp_path / "cloud.ply").write_bytes(trimesh.PointCloud(np.random.rand(20, 3)).export(file_type="ply"))
    with pytest.raises(ShapeError, match="cloud.ply: no faces"):
        load_mesh(tmp_path / "cloud.ply")
    (tmp_path / "m.xyz").write_text("0 0 0\n")
    with pytest.raises(ShapeError, match="unsupported mesh format '.xyz'"):
        load_mesh(tmp_path / "m.xyz")
    with pytest.raises(FileNotFoundError, match="missing.obj: no such mesh file"):
        load_mesh(tmp_path / "missing.obj")


def test_discover_folder_recursively(tmp_path):
    for rel in ["a/one.obj", "a/b/two.ply", "c/three.stl", "four.off"]:
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        BOX.export(tmp_path / rel)
    write_sidecar(tmp_path / "a/one.parts.json", np.zeros(12), ["x"])  # sidecars are not inputs
    (tmp_path / "notes.txt").write_text("not a mesh")
    items = discover(tmp_path)
    assert [it.key for it in items] == ["a/b/two", "a/one", "c/three", "four"]
    assert all(it.kind == "mesh" for it in items)
    single = discover(tmp_path / "four.off")
    assert [it.key for it in single] == ["four"]
    with pytest.raises(FileNotFoundError, match="nowhere: no such file or folder"):
        discover(tmp_path / "nowhere")


def test_discover_shapenet_layout(tmp_path):
    for synset, model in [("02691156", "1a2b3c"), ("03001627", "9f8e7d"), ("03001627", "00aa11")]:
        models = tmp_path / synset / model / "models"
        models.mkdir(parents=True)
        BOX.export(models / "model_normalized.obj")
        (models / "model_normalized.mtl").write_text("newmtl x\n")
        BOX.export(models / "extra_part.obj")  # other files of the model folder are not shapes
    items = discover(tmp_path)
    assert [(it.key, it.category) for it in items] == [
        ("02691156/1a2b3c", "airplane"), ("03001627/00aa11", "chair"), ("03001627/9f8e7d", "chair")]


def test_pts_seg_point_clouds(tmp_path):
    rng = np.random.default_rng(0)
    P = rng.random((50, 3))
    seg = rng.integers(1, 4, 50)
    seg[:3] = 0  # unlabelled
    # ShapeNet-Part layout: <synset>/points/X.pts and <synset>/points_label/X.seg
    (tmp_path / "03001627/points").mkdir(parents=True)
    (tmp_path / "03001627/points_label").mkdir(parents=True)
    np.savetxt(tmp_path / "03001627/points/abc.pts", P)
    np.savetxt(tmp_path / "03001627/points_label/abc.seg", seg, fmt="%d")
    # side by side
    np.savetxt(tmp_path / "loose.pts", P[:10])
    np.savetxt(tmp_path / "loose.seg", seg[:10], fmt="%d")
    items = discover(tmp_path)
    assert [(it.key, it.kind, it.category) for it in items] == [("03001627/abc", "points", "chair"),
                                                                ("loose", "points", "")]
    raw = load_points(items[0].path, items[0].seg)
    np.testing.assert_allclose(raw.vertices, P)
    np.testing.assert_array_equal(raw.labels, seg - 1)
    assert raw.part_names == ("part_1", "part_2", "part_3") and raw.faces.shape == (0, 3)
    np.savetxt(tmp_path / "loose.seg", seg[:7], fmt="%d")
    with pytest.raises(ShapeError, match="loose.seg: 7 labels for 10 points"):
        load_points(tmp_path / "loose.pts", tmp_path / "loose.seg")
    (tmp_path / "bad.pts").write_text("1 2\n3 4\n")
    with pytest.raises(ShapeError, match="expected 3 coordinates per line"):
        load_points(tmp_path / "bad.pts")


def test_write_mesh_is_atomic_and_checks_format(tmp_path):
    write_mesh(tmp_path / "b.ply", BOX.vertices, BOX.faces)
    assert not list(tmp_path.glob("*.tmp"))
    with pytest.raises(ValueError, match="unsupported mesh format 'dae'"):
        write_mesh(tmp_path / "b.dae", BOX.vertices, BOX.faces)


def test_shapenet_info():
    from pathlib import Path

    assert shape_io.shapenet_info(Path("x/02691156/abc/models/model_normalized.obj")) == ("02691156", "abc")
    assert shape_io.shapenet_info(Path("03001627/def/model.obj")) == ("03001627", "def")
    assert shape_io.shapenet_info(Path("chairs/c.obj")) is None
