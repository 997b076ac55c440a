"""Procedural collections: every shape is one watertight manifold with exact part labels."""

import numpy as np
import pytest
import trimesh
from common import assert_same_mesh

from fine2coarse.data.generators import CATEGORIES, PART_NAMES, SUBTYPES, generate_shape

# every sub-type several times (index i has sub-type i % k)
COUNT = 30


@pytest.fixture(scope="module")
def shapes():
    return {cat: [generate_shape(cat, seed=0, index=i) for i in range(COUNT)] for cat in CATEGORIES}


@pytest.mark.parametrize("category", CATEGORIES)
def test_watertight_single_component_positive_volume(shapes, category):
    for s in shapes[category]:
        m = trimesh.Trimesh(s.vertices, s.faces, process=True)  # merges vertices as any reader would
        assert m.is_watertight, (category, s.index, s.subtype)
        assert m.is_winding_consistent, (category, s.index)
        assert len(m.split(only_watertight=False)) == 1, (category, s.index, s.subtype)
        assert m.volume > 0, (category, s.index)
        # a watertight closed surface has Euler characteristic 2 - 2 genus: an even number
        assert m.euler_number % 2 == 0


@pytest.mark.parametrize("category", CATEGORIES)
def test_labels_cover_every_face_and_declared_parts_present(shapes, category):
    for s in shapes[category]:
        assert s.part_names == PART_NAMES[category]
        assert s.face_labels.shape == (len(s.faces),) and s.face_labels.dtype == np.int16
        assert (s.face_labels >= 0).all() and (s.face_labels < len(s.part_names)).all()
        present = set(np.unique(s.face_labels).tolist())
        assert present == set(s.parts_used), (category, s.index, s.subtype, present, s.parts_used)


def test_each_category_has_its_core_parts(shapes):
    core = {"chair": {"back", "seat", "leg"}, "table": {"top", "support"},
            "airplane": {"body", "wing", "tail"}, "human": {"head", "torso", "arm", "leg"}}
    for cat, names in core.items():
        for s in shapes[cat]:
            have = {s.part_names[k] for k in np.unique(s.face_labels)}
            assert names <= have, (cat, s.index, have)
    # optional parts occur in some shapes and not in others
    arms = [3 in s.parts_used for s in shapes["chair"]]
    engines = [3 in s.parts_used for s in shapes["airplane"]]
    assert any(arms) and not all(arms)
    assert any(engines) and not all(engines)


@pytest.mark.parametrize("category", CATEGORIES)
def test_deterministic_per_seed_and_index(category):
    a, b = generate_shape(category, 7, 4), generate_shape(category, 7, 4)
    assert_same_mesh(a, b)
    c = generate_shape(category, 8, 4)
    assert a.subtype == c.subtype  # the sub-type follows the index
    assert a.vertices.shape != c.vertices.shape or not np.allclose(a.vertices, c.vertices)


@pytest.mark.parametrize("category", CATEGORIES)
def test_subtypes_balanced_and_recorded(shapes, category):
    k = len(SUBTYPES[category])
    got = [s.subtype for s in shapes[category]]
    assert got == [SUBTYPES[category][i % k] for i in range(COUNT)]


def test_subtypes_differ_in_structure(shapes):
    """Sub-types are structurally different: leave-one-out nearest neighbour on a coarse 4^3
    histogram of surface samples (normalised frame) finds the sub-type far better than chance."""
    from fine2coarse.data.normalize import normalize_vertices
    from fine2coarse.data.sampling import sample_surface

    for cat in CATEGORIES:
        feats, labels = [], []
        for s in shapes[cat]:
            V = normalize_vertices(s.vertices)[0]
            P, _, _ = sample_surface(V, s.faces, 3000, np.random.default_rng(s.index))
            h, _ = np.histogramdd(P, bins=4, range=[(-0.5, 0.5)] * 3)
            feats.append(h.ravel() / len(P))
            labels.append(s.subtype)
        X, y = np.array(feats), np.array(labels)
        d = np.linalg.norm(X[:, None] - X[None], axis=-1) + np.eye(len(X)) * 1e9
        acc = (y[d.argmin(1)] == y).mean()
        assert acc > 1.5 / len(SUBTYPES[cat]), (cat, acc)


def test_upright_conventions(shapes):
    for cat in ("chair", "table"):
        for s in shapes[cat]:
            lo = s.vertices.min(0)
            # standing on the floor y = 0 (the tilted end disc of a splayed round leg dips below by < 1 cm)
            assert -0.01 < lo[1] < 1e-6, (cat, s.index, lo)
    for s in shapes["human"]:
        ext = s.vertices.max(0) - s.vertices.min(0)
        if s.subtype in ("standing", "walking"):
            assert ext[1] > ext[0] and ext[1] > ext[2]  # tall along y
    for s in shapes["airplane"]:
        ext = s.vertices.max(0) - s.vertices.min(0)
        assert ext[1] < min(ext[0], ext[2])  # flat along y; fuselage along z, wings along x
        body = s.vertices[s.faces[s.face_labels == 0]].reshape(-1, 3)
        assert np.ptp(body[:, 2]) > 3 * np.ptp(body[:, 0])


def test_unknown_category_or_subtype():
    with pytest.raises(ValueError, match="unknown category 'sofa'"):
        generate_shape("sofa")
    with pytest.raises(ValueError, match="unknown subtype 'rocking'"):
        generate_shape("chair", subtype="rocking")


# ---- random part assemblies (the variety corpus's "assembly" category, generators/assembly.py) ----------------
ASSEMBLY_COUNT = 4 * 6  # every sub-type four times


@pytest.fixture(scope="module")
def assemblies():
    from fine2coarse.data.generators import generate_variety_shape

    return [generate_variety_shape("assembly", seed=0, index=i) for i in range(ASSEMBLY_COUNT)]


def _assembly_parts(index: int, seed: int = 0):
    """The labelled solids (before the union) of assembly `index`, drawn as generate_variety_shape draws them."""
    from fine2coarse.data.generators import VARIETY_STREAM, assembly

    subtype = assembly.SUBTYPES[index % len(assembly.SUBTYPES)]
    a, params = assembly.generate(np.random.default_rng([seed, index, VARIETY_STREAM]), subtype)
    return a, params, subtype


def test_assemblies_watertight_one_body_unit_diagonal_on_the_floor(assemblies):
    from fine2coarse.data.generators.assembly import SUBTYPES

    assert [s.subtype for s in assemblies] == [SUBTYPES[i % len(SUBTYPES)] for i in range(ASSEMBLY_COUNT)]
    for s in assemblies:
        m = trimesh.Trimesh(s.vertices, s.faces, process=True)
        where = (s.index, s.subtype)
        assert m.is_watertight and m.is_winding_consistent and m.volume > 0, where
        assert len(m.split(only_watertight=False)) == 1, where
        lo, hi = s.vertices.min(0), s.vertices.max(0)
        assert np.linalg.norm(hi - lo) == pytest.approx(1.0, abs=1e-6), where
        assert lo[1] == pytest.approx(0.0, abs=1e-6), where  # standing on y = 0
        assert lo[0] == pytest.approx(-hi[0], abs=1e-6) and lo[2] == pytest.approx(-hi[2], abs=1e-6), where


def test_assembly_labels_cover_every_face(assemblies):
    from fine2coarse.data.generators.assembly import PART_NAMES

    for s in assemblies:
        assert s.part_names == PART_NAMES and s.category == "assembly"
        assert s.face_labels.shape == (len(s.faces),) and s.face_labels.dtype == np.int16
        assert (s.face_labels >= 0).all() and (s.face_labels < len(PART_NAMES)).all(), s.index
        assert set(np.unique(s.face_labels).tolist()) == set(s.parts_used), s.index


def test_assembly_parts_touch_and_the_sub_types_have_their_parts():
    for i in range(ASSEMBLY_COUNT):
        a, params, subtype = _assembly_parts(i)
        n = len(a.solids)
        assert n == params["parts"]
        overlap = np.zeros((n, n))
        for j in range(n):
            for k in range(j + 1, n):
                overlap[j, k] = overlap[k, j] = (a.solids[j] ^ a.solids[k]).volume()
        # every part shares volume with another one; in a free assembly with one placed before it
        assert (overlap.max(1) > 0).all(), (i, subtype, overlap)
        if subtype == "free":
            assert 2 <= n <= 12
            assert all(overlap[k, :k].max() > 0 for k in range(1, n)), (i, overlap)
        names = [a.part_names[label] for label in a.labels]
        count = {name: names.count(name) for name in set(names)}
        expect = {"lamp": lambda c: c.get("base") == 1 and c.get("shade") in (1, 2) and c["arm"] == c["shade"] + 1,
                  "mug": lambda c: c.get("body") == 1 and c.get("handle", 0) == int(params["handle"]),
                  "vehicle": lambda c: c.get("wheel") in (4, 6) and c.get("body") == 2,
                  "shelf": lambda c: c.get("side") == 2 and c.get("board", 0) >= 2,
                  "animal": lambda c: c.get("leg") == 4 and c.get("tail") == 1 and c.get("head", 0) >= 1,
                  "free": lambda c: set(c) <= {"body", "part"} and c["body"] == 1}[subtype]
        assert expect(count), (i, subtype, count)


def test_assemblies_deterministic_per_seed_and_index():
    from fine2coarse.data.generators import generate_variety_shape

    a, b = generate_variety_shape("assembly", 7, 5), generate_variety_shape("assembly", 7, 5)
    assert_same_mesh(a, b)
    c = generate_variety_shape("assembly", 8, 5)
    assert a.subtype == c.subtype == "free"
    assert a.vertices.shape != c.vertices.shape or not np.allclose(a.vertices, c.vertices)
    with pytest.raises(ValueError, match="unknown subtype 'boat'"):
        generate_variety_shape("assembly", subtype="boat")
