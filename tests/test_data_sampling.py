"""X_S and X_V: points on the surface with the right normals and labels, uniform by area; points
uniform inside; clear errors on open surfaces."""

import numpy as np
import pytest
import trimesh

from fine2coarse.data.generators import generate_shape
from fine2coarse.data.inside import candidate_cells, occupancy_grid
from fine2coarse.data.normalize import normalize_vertices
from fine2coarse.data.sampling import estimate_normals, sample_surface, sample_volume

HALF = np.array([0.2, 0.1, 0.3])
BOX = trimesh.creation.box(2 * HALF)


def test_surface_points_on_box_faces_area_weighted():
    rng = np.random.default_rng(0)
    n = 20000
    P, N, L = sample_surface(BOX.vertices, BOX.faces, n, rng)
    assert P.dtype == np.float32 and N.dtype == np.float32 and L.dtype == np.int16 and (L == -1).all()
    on_face = np.isclose(np.abs(P), HALF, atol=1e-6)  # (n, 3): which coordinate is at +-half
    assert on_face.any(1).all()
    axis = on_face.argmax(1)
    np.testing.assert_allclose(np.abs(P).max(0), HALF, atol=1e-6)
    # normals: the outward axis of the face the point is on
    expected = np.zeros_like(P)
    expected[np.arange(n), axis] = np.sign(P[np.arange(n), axis])
    single = on_face.sum(1) == 1  # not within 1e-6 of an edge
    assert single.mean() > 0.999
    np.testing.assert_allclose(N[single], expected[single], atol=1e-6)
    # area weighting: the share of points on faces normal to axis a is area_a / total (binomial 5 sigma)
    area = np.array([HALF[1] * HALF[2], HALF[2] * HALF[0], HALF[0] * HALF[1]])
    share = area / area.sum()
    got = np.bincount(axis, minlength=3) / n
    assert np.all(np.abs(got - share) < 5 * np.sqrt(share * (1 - share) / n))
    # uniform within a face: mean of the in-plane coordinates is 0
    top = axis == 1
    assert np.abs(P[top][:, [0, 2]].mean(0)).max() < 5 * HALF.max() / np.sqrt(3 * top.sum())


def test_surface_labels_are_those_of_the_face_under_the_point():
    s = generate_shape("chair", 0, 3)
    V = normalize_vertices(s.vertices)[0]
    P, N, L = sample_surface(V, s.faces, 3000, np.random.default_rng(1), s.face_labels)
    m = trimesh.Trimesh(V, s.faces, process=False)
    _, dist, tri = trimesh.proximity.closest_point(m, P)
    assert dist.max() < 1e-6
    # where the point lies on one face only (not on an edge shared by two labels), labels agree
    agree = (s.face_labels[tri] == L).mean()
    assert agree > 0.99
    np.testing.assert_allclose(np.linalg.norm(N, axis=1), 1, atol=1e-5)
    assert set(np.unique(L)) == set(np.unique(s.face_labels))


@pytest.mark.parametrize("use_cells", [False, True])
def test_volume_points_uniform_inside_box(use_cells):
    rng = np.random.default_rng(2)
    V, F = BOX.vertices, BOX.faces
    cells = candidate_cells(occupancy_grid(V, F), V, F) if use_cells else None
    n = 20000
    X = sample_volume(V, F, n, rng, cells)
    assert X.shape == (n, 3) and X.dtype == np.float32
    assert np.all(np.abs(X) <= HALF + 1e-6)
    # uniform in the box: mean 0 and variance (2 h)^2 / 12 per axis
    np.testing.assert_allclose(X.mean(0), 0, atol=5 * HALF.max() / np.sqrt(3 * n))
    np.testing.assert_allclose(X.var(0), (2 * HALF) ** 2 / 12, rtol=0.05)


def test_volume_points_inside_a_torus():
    R, r = 0.3, 0.1
    t = trimesh.creation.torus(R, r, major_sections=48, minor_sections=24)
    V, F = t.vertices, t.faces
    X = sample_volume(V, F, 5000, np.random.default_rng(3), candidate_cells(occupancy_grid(V, F), V, F))
    d = (np.sqrt(X[:, 0] ** 2 + X[:, 1] ** 2) - R) ** 2 + X[:, 2] ** 2
    assert np.all(d < (r * 1.01) ** 2)
    # the hole of the torus is empty, and the ring is filled all around
    angle = np.arctan2(X[:, 1], X[:, 0])
    counts = np.histogram(angle, bins=8, range=(-np.pi, np.pi))[0]
    assert counts.min() > 0.8 * counts.mean()


def test_open_sheet_has_no_volume():
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0.0]]) - 0.5
    F = np.array([[0, 1, 2], [0, 2, 3]])
    with pytest.raises(ValueError, match="no enclosed volume"):
        sample_volume(V, F, 100, np.random.default_rng(0), max_candidates=50000)


def test_zero_area_surface_is_an_error():
    V = np.zeros((3, 3))
    with pytest.raises(ValueError, match="total area is zero"):
        sample_surface(V, np.array([[0, 1, 2]]), 10, np.random.default_rng(0))


def test_estimated_normals_of_a_sphere_point_cloud():
    rng = np.random.default_rng(4)
    P = rng.normal(size=(2000, 3))
    P /= np.linalg.norm(P, axis=1, keepdims=True)
    N = estimate_normals(P)
    assert np.einsum("ij,ij->i", N, P).min() > 0.95


def _sample_volume_whole_batches(V, F, count, rng, cells=None, max_candidates=4_000_000):
    """sample_volume with every candidate of a batch tested (the reference for its early stop)."""
    from fine2coarse import grid
    from fine2coarse.data.inside import inside

    lo, hi = V.min(0), V.max(0)
    step = 2 * grid.EXTENT / grid.RESOLUTION

    def propose(k):
        if cells is None:
            return lo + (hi - lo) * rng.random((k, 3))
        return -grid.EXTENT + (cells[rng.integers(0, len(cells), k)] + rng.random((k, 3))) * step

    got, tried, n = [], 0, 0
    batch = max(4 * count, 20000)
    while n < count and tried < max_candidates:
        q = propose(batch)
        keep = q[inside(V, F, q)]
        got.append(keep)
        n += len(keep)
        tried += batch
        if n < count:
            rate = max(n / tried, 1.0 / max_candidates)
            batch = max(1, int(min(max_candidates - tried, 8 * batch, max(batch, 1.2 * (count - n) / rate))))
    return np.concatenate(got)[:count].astype(np.float32)


@pytest.mark.parametrize("count, shape", [(4096, "ball, cells"), (30000, "ball"), (500, "two balls")])
def test_sample_volume_stops_testing_early_and_keeps_the_same_points(count, shape):
    """The inside test stops once `count` points are in: the same points (and the same generator state after)
    as testing every candidate, with candidate cells, in one batch and in several (two small balls in opposite
    corners of their box: 0.3 % of the candidates inside)."""
    ball = trimesh.creation.icosphere(2)
    if shape == "two balls":
        small = trimesh.creation.icosphere(2, radius=0.1)
        ball = trimesh.util.concatenate([small, small.copy().apply_translation([2.0, 2.0, 2.0])])
    V, *_ = normalize_vertices(ball.vertices)
    F = ball.faces
    with_cells = shape.endswith("cells")
    cells = candidate_cells(occupancy_grid(V, F), V, F) if with_cells else None
    a, b = np.random.default_rng(11), np.random.default_rng(11)
    got = sample_volume(V, F, count, a, cells)
    ref = _sample_volume_whole_batches(V, F, count, b, cells)
    np.testing.assert_array_equal(got, ref)
    assert a.random() == b.random()
