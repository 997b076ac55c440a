"""scripts/collect_real_meshes.py's part labels of the TOSCA bodies: the T-pose rules against the exact labels
of the procedural T-pose humans, and the carry-over of pose 0's labels to the other poses by vertex index."""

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
