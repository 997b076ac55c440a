"""The winding-number inside test and the 128^3 occupancy, on meshes with holes, against analytic and
float64 brute-force references."""

import numpy as np
import pytest
import trimesh

from fine2coarse import grid
from fine2coarse.data.generators import generate_shape
from fine2coarse.data.inside import inside, occupancy_grid, winding_number
from fine2coarse.data.normalize import normalize_vertices

CAP = 0.6  # the sphere is cut at z = CAP: a hole of half-angle arccos(CAP)


def brute_force_winding(V, F, Q):
    """sum_f Omega_f(q) / 4 pi with van Oosterom & Strackee's solid angle, float64, one query at a time."""
    out = []
    for q in np.asarray(Q, np.float64):
        a, b, c = V[F[:, 0]] - q, V[F[:, 1]] - q, V[F[:, 2]] - q
        la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))
        num = np.einsum("ij,ij->i", a, np.cross(b, c))
        den = la * lb * lc + np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", b, c) * la \
            + np.einsum("ij,ij->i", c, a) * lb
        out.append(2 * np.arctan2(num, den).sum() / (4 * np.pi))
    return np.array(out)


def open_sphere_mesh(cap: float = CAP, n_lat: int = 40, n_lon: int = 80):
    """A unit latitude-longitude sphere without the cap z > cap: its hole is the planar circle
    z = cap (boundary vertices exactly on it), outward-oriented faces."""
    theta = np.linspace(np.arccos(cap), np.pi, n_lat + 1)[:-1]  # polar angles of the rings
    phi = np.linspace(0, 2 * np.pi, n_lon, endpoint=False)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    V = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], -1).reshape(-1, 3)
    V = np.vstack([V, [0, 0, -1.0]])  # the south pole
    F = []
    for i in range(n_lat - 1):
        for j in range(n_lon):
            a, b = i * n_lon + j, i * n_lon + (j + 1) % n_lon
            c, d = a + n_lon, b + n_lon
            F += [[a, c, b], [b, c, d]]
    last, pole = (n_lat - 1) * n_lon, len(V) - 1
    F += [[last + j, pole, last + (j + 1) % n_lon] for j in range(n_lon)]
    F = np.array(F, dtype=np.int64)
    m = trimesh.Trimesh(V, F, process=False)
    # outward: the closed-up mesh (with the hole filled by a fan) has positive volume
    if m.volume < 0:
        F = F[:, ::-1]
    return V, F


@pytest.fixture(scope="module")
def open_sphere():
    return open_sphere_mesh()


def test_winding_number_analytic_on_axis(open_sphere):
    """On the axis, w = 1 - Omega_disc / 4 pi with the missing disc of radius a at height CAP:
    Omega_disc = 2 pi (1 - d / sqrt(d^2 + a^2)), d = CAP - z (the open surface has the disc's boundary)."""
    V, F = open_sphere
    z = np.array([-0.8, -0.5, 0.0, 0.3, 0.5])
    Q = np.stack([np.zeros_like(z), np.zeros_like(z), z], 1)
    a = np.sqrt(1 - CAP**2)
    d = CAP - z
    expected = 1 - (1 - d / np.sqrt(d**2 + a**2)) / 2
    w = winding_number(V, F, Q)
    np.testing.assert_allclose(w, expected, atol=0.01)  # the polygonal sphere and hole vs the true circle
    np.testing.assert_allclose(w[2], (1 + CAP) / 2, atol=0.01)  # the centre


def test_fast_winding_number_matches_float64_brute_force(open_sphere):
    V, F = open_sphere
    rng = np.random.default_rng(1)
    Q = rng.uniform(-1.5, 1.5, (200, 3))
    # the Barnes-Hut far field is an approximation: a few 1e-3, far below the margin to the 1/2 threshold
    np.testing.assert_allclose(winding_number(V, F, Q), brute_force_winding(V, F, Q), atol=5e-3)


def test_inside_open_sphere_versus_ball(open_sphere):
    V, F = open_sphere
    rng = np.random.default_rng(2)
    Q = rng.uniform(-1.2, 1.2, (20000, 3))
    r = np.linalg.norm(Q, axis=1)
    got = inside(V, F, Q)
    # the winding number closes the hole with the w = 1/2 "film" across it, here the disc z = CAP:
    # inside the ball below the disc is inside, the cap region above it is not
    below = (r < 0.9) & (Q[:, 2] < CAP - 0.1)
    cap = (r < 0.9) & (Q[:, 2] > CAP + 0.1)
    far = r > 1.1
    assert below.sum() > 1000 and cap.sum() > 30
    assert got[below].all()
    assert not got[cap].any()
    assert not got[far].any()
    # flipped orientation everywhere: the same answer (|w| > 1/2)
    np.testing.assert_array_equal(inside(V, F[:, ::-1], Q), got)


def test_occupancy_grid_of_open_sphere_versus_analytic_ball(open_sphere):
    V, F = open_sphere
    Vn = V * 0.45  # inside the grid's cube
    occ = occupancy_grid(Vn, F)
    assert occ.shape == (grid.RESOLUTION**3,) and occ.dtype == bool
    X = grid.grid_points(dtype=np.float64) / 0.45
    r = np.linalg.norm(X, axis=1)
    ball = (r < 1) & (X[:, 2] < CAP)  # the ball below the disc that closes the hole
    cell = 1.0 / grid.RESOLUTION / 0.45
    wrong = occ != ball
    # every disagreement lies within two cells of the sphere or of the disc
    near = (np.abs(r - 1) < 2 * cell * np.sqrt(3)) | (np.abs(X[:, 2] - CAP) < 2 * cell)
    assert near[wrong].all()
    assert wrong.sum() < 0.01 * ball.sum()


def test_occupancy_grid_is_inside_at_the_cell_centres(open_sphere):
    """The grid (bounding-box culled, 'ij' order) equals the inside test at grid.grid_points, and the
    split triangles of the fast path give the winding number of the unsplit mesh."""
    for cat, i in [("chair", 1), ("airplane", 0), ("human", 4)]:
        s = generate_shape(cat, 0, i)
        V = normalize_vertices(s.vertices)[0]
        occ = occupancy_grid(V, s.faces, resolution=32)
        assert occ.sum() > 10
        Q = grid.grid_points(32, dtype=np.float64)
        np.testing.assert_array_equal(occ, inside(V, s.faces, Q))
        w_split = winding_number(V, s.faces, Q[::97])
        w_plain = winding_number(V, s.faces, Q[::97], max_edge=None)
        np.testing.assert_allclose(w_split, w_plain, atol=2e-2)
        np.testing.assert_allclose(w_split, brute_force_winding(V, s.faces, Q[::97]), atol=1e-2)


def test_occupancy_volume_matches_mesh_volume():
    s = generate_shape("table", 0, 1)
    V = normalize_vertices(s.vertices)[0]
    occ = occupancy_grid(V, s.faces)
    vol = trimesh.Trimesh(V, s.faces).volume
    assert abs(occ.sum() / grid.RESOLUTION**3 - vol) < 0.05 * vol


def test_inside_degenerate_inputs():
    Q = np.zeros((4, 3))
    assert not inside(np.zeros((0, 3)), np.zeros((0, 3), np.int64), Q).any()
    box = trimesh.creation.box((1, 1, 1))
    far = np.array([[5.0, 0, 0], [0, -5.0, 0]])
    assert not inside(box.vertices, box.faces, far).any()
    assert inside(box.vertices, box.faces, np.zeros((1, 3))).all()
    assert winding_number(box.vertices, box.faces, np.zeros((0, 3))).shape == (0,)


def _plane_cells_one_by_one(V, F, resolution=grid.RESOLUTION):
    """surface_cells' plane test for the large triangles, one triangle at a time (the reference)."""
    T = V[F]
    step = 2 * grid.EXTENT / resolution
    lo = np.clip(np.floor((T.min(1) + grid.EXTENT) / step - 1e-6).astype(np.int64), 0, resolution - 1)
    hi = np.clip(np.floor((T.max(1) + grid.EXTENT) / step + 1e-6).astype(np.int64), 0, resolution - 1)
    mark = np.zeros((resolution,) * 3, dtype=bool)
    c = grid.cell_centres(resolution)
    for tri, l0, h0 in zip(T, lo, hi):
        if (h0 - l0).max() <= 2:
            continue
        n = np.cross(tri[1] - tri[0], tri[2] - tri[0])
        X, Y, Z = np.meshgrid(c[l0[0]:h0[0] + 1], c[l0[1]:h0[1] + 1], c[l0[2]:h0[2] + 1], indexing="ij")
        dist = np.abs(n[0] * (X - tri[0, 0]) + n[1] * (Y - tri[0, 1]) + n[2] * (Z - tri[0, 2]))
        mark[l0[0]:h0[0] + 1, l0[1]:h0[1] + 1, l0[2]:h0[2] + 1] |= dist <= 0.5 * step * np.abs(n).sum() * (1 + 1e-9)
    return mark


def test_surface_cells_mark_the_cells_of_the_one_by_one_plane_test_and_every_face():
    from fine2coarse.data import inside as inside_module

    rng = np.random.default_rng(3)
    V = rng.uniform(-0.5, 0.5, (300, 3))
    F = rng.integers(0, len(V), (200, 3))  # large slanted triangles everywhere
    small = trimesh.creation.icosphere(2, radius=0.1)
    V = np.vstack([V, small.vertices])
    F = np.vstack([F, small.faces + 300])
    F = F[(F[:, 0] != F[:, 1]) & (F[:, 1] != F[:, 2]) & (F[:, 0] != F[:, 2])]
    res = 48
    got = inside_module.surface_cells(V, F, res)
    ref = _plane_cells_one_by_one(V, F, res)
    assert (ref & ~got).sum() == 0
    # small chunks (many passes) mark the same cells as one pass
    T, step = V[F], 2 * grid.EXTENT / res
    lo = np.clip(np.floor((T.min(1) + grid.EXTENT) / step - 1e-6).astype(np.int64), 0, res - 1)
    hi = np.clip(np.floor((T.max(1) + grid.EXTENT) / step + 1e-6).astype(np.int64), 0, res - 1)
    big = (hi - lo).max(1) > 2
    for chunk in (1, 997, 1 << 21):
        mark = np.zeros((res,) * 3, dtype=bool)
        inside_module._mark_plane_cells(mark, T[big], lo[big], hi[big], grid.cell_centres(res), step, chunk=chunk)
        assert np.array_equal(mark, ref)
    # every sampled surface point lies in a marked cell
    P = trimesh.Trimesh(V, F, process=False).sample(20000, seed=0)
    idx = np.clip(np.floor((P + grid.EXTENT) / step).astype(int), 0, res - 1)
    assert got[idx[:, 0], idx[:, 1], idx[:, 2]].all()
