"""fine2coarse.geometry against float64 brute-force references and geometric invariants."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from common import assert_close, random_cuboids

from fine2coarse import geometry as G

D = torch.float64


# -------------------------------------------------------------------------------------------------
# Brute-force references (deliberately different algorithms from the library's)
def face_rectangles_distance(x_local: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Exact distance of local points (N, 3) to the surface of the box [-s, s]: min over the 6 face
    rectangles of the distance to the clamped projection."""
    best = np.full(len(x_local), np.inf)
    for axis in range(3):
        for side in (-1.0, 1.0):
            proj = np.clip(x_local, -s, s)
            proj[:, axis] = side * s[axis]
            best = np.minimum(best, np.linalg.norm(x_local - proj, axis=1))
    return best


def dense_surface(s: np.ndarray, n: int) -> np.ndarray:
    """Points on a regular n x n grid on every face of [-s, s] (edges and corners included)."""
    u = np.linspace(-1, 1, n)
    uu, vv = np.meshgrid(u, u, indexing="ij")
    out = []
    for axis in range(3):
        a, b = (axis + 1) % 3, (axis + 2) % 3
        for side in (-1.0, 1.0):
            p = np.zeros((n * n, 3))
            p[:, axis] = side
            p[:, a], p[:, b] = uu.ravel(), vv.ravel()
            out.append(p * s)
    return np.concatenate(out)


def dense_solid(s: np.ndarray, n: int) -> np.ndarray:
    u = np.linspace(-1, 1, n)
    return np.stack(np.meshgrid(u, u, u, indexing="ij"), -1).reshape(-1, 3) * s


def special_local_points(s: np.ndarray, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Points in the local frame: inside, on faces, on edges, at corners, outside (near and far)."""
    signs = np.array([[(k >> i) & 1 for i in range(3)] for k in range(8)]) * 2.0 - 1
    faces = rng.uniform(-1, 1, (12, 3))
    faces[np.arange(12), np.arange(12) % 3] = np.where(np.arange(12) % 2, 1.0, -1.0)
    edges = rng.uniform(-1, 1, (12, 3))
    for i in range(12):
        a, b = [(0, 1), (1, 2), (2, 0)][i % 3]
        edges[i, a], edges[i, b] = signs[i % 8][a], signs[i % 8][b]
    return {
        "inside": rng.uniform(-0.95, 0.95, (20, 3)) * s,
        "centre": np.zeros((1, 3)),
        "face": faces * s,
        "edge": edges * s,
        "corner": signs * s,
        "near": rng.uniform(-1.2, 1.2, (40, 3)) * s,
        "far": rng.uniform(-3, 3, (40, 3)),
    }


def world(local: np.ndarray, R: np.ndarray, t: np.ndarray) -> np.ndarray:
    return local @ R.T + t


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_distance_matches_exact_face_reference(seed, device):
    rng = np.random.default_rng(seed)
    r, t, s = random_cuboids(1, 1, seed, device=device)
    R = G.quaternion_to_matrix(r)[0, 0].cpu().numpy()
    s_np, t_np = s[0, 0].cpu().numpy(), t[0, 0].cpu().numpy()
    for name, local in special_local_points(s_np, rng).items():
        x = torch.tensor(world(local, R, t_np), device=device)[None]
        surface = G.point_cuboid_distance(x, r, t, s)[0, :, 0].cpu().numpy()
        solid = G.point_cuboid_distance(x, r, t, s, solid=True)[0, :, 0].cpu().numpy()
        ref = face_rectangles_distance(local, s_np)
        inside = np.all(np.abs(local) <= s_np + 1e-12, axis=1)
        assert_close(surface, ref, atol=1e-10, msg=name)
        assert_close(solid, np.where(inside, 0.0, ref), atol=1e-10, msg=name)
        if name in ("face", "edge", "corner"):
            assert np.abs(surface).max() < 1e-10 and np.abs(solid).max() < 1e-10


@pytest.mark.parametrize("seed", [3, 4])
def test_distance_matches_dense_sampling(seed):
    """Against a dense sampling of the surface and of the solid (error at most the sampling spacing)."""
    rng = np.random.default_rng(seed)
    r, t, s = random_cuboids(1, 1, seed)
    R = G.quaternion_to_matrix(r)[0, 0].numpy()
    s_np, t_np = s[0, 0].numpy(), t[0, 0].numpy()
    n = 81
    spacing = np.linalg.norm(2 * s_np / (n - 1)) / 2  # half the cell diagonal bounds the sampling error
    local = np.concatenate(list(special_local_points(s_np, rng).values()))
    x = world(local, R, t_np)
    surf_samples = world(dense_surface(s_np, n), R, t_np)
    solid_samples = world(dense_solid(s_np, 41), R, t_np)
    ref_surface = np.sqrt(((x[:, None] - surf_samples[None]) ** 2).sum(-1)).min(1)
    ref_solid = np.sqrt(((x[:, None] - solid_samples[None]) ** 2).sum(-1)).min(1)
    got_surface = G.point_cuboid_distance(torch.tensor(x)[None], r, t, s)[0, :, 0].numpy()
    got_solid = G.point_cuboid_distance(torch.tensor(x)[None], r, t, s, solid=True)[0, :, 0].numpy()
    # the sampled reference over-estimates by at most the spacing, never under-estimates
    assert np.all(got_surface <= ref_surface + 1e-12) and np.all(ref_surface - got_surface <= spacing)
    spacing_solid = np.linalg.norm(2 * s_np / 40) / 2
    assert np.all(got_solid <= ref_solid + 1e-12) and np.all(ref_solid - got_solid <= spacing_solid)


def test_distance_batched_shapes_and_independence():
    r, t, s = random_cuboids(B=3, M=4, seed=5)
    x = torch.rand(3, 7, 3, dtype=D) - 0.5
    d = G.point_cuboid_distance(x, r, t, s)
    assert d.shape == (3, 7, 4)
    for b in range(3):
        for m in range(4):
            one = G.point_cuboid_distance(x[b:b + 1], r[b:b + 1, m:m + 1], t[b:b + 1, m:m + 1], s[b:b + 1, m:m + 1])
            torch.testing.assert_close(d[b, :, m], one[0, :, 0])


def test_points_inside_matches_solid_distance(device):
    r, t, s = random_cuboids(B=2, M=3, seed=6, device=device)
    x = (torch.rand(2, 500, 3, dtype=D) - 0.5).to(device)
    inside = G.points_inside(x, r, t, s)
    solid = G.point_cuboid_distance(x, r, t, s, solid=True)
    assert inside.shape == (2, 500, 3) and inside.any() and (~inside).any()
    assert torch.equal(inside, solid == 0)


# -------------------------------------------------------------------------------------------------
# Rotations and frames
def test_quaternion_matrix_is_a_rotation_and_round_trips():
    q = G.normalize_quaternion(torch.randn(200, 4, dtype=D))
    # include rotations by ~180 degrees (w ~ 0), where a naive conversion breaks
    q = torch.cat([q, G.normalize_quaternion(torch.tensor([[1e-9, 1, 0, 0], [0, 0, 1, 1], [0, 1, -1, 1e-7]], dtype=D))])
    R = G.quaternion_to_matrix(q)
    eye = torch.eye(3, dtype=D).expand_as(R)
    torch.testing.assert_close(R @ R.transpose(-1, -2), eye, atol=1e-12, rtol=0)
    torch.testing.assert_close(torch.linalg.det(R), torch.ones(len(q), dtype=D))
    q2 = G.matrix_to_quaternion(R)
    sign = torch.where((q * q2).sum(-1, keepdim=True) < 0, -1.0, 1.0).to(D)
    torch.testing.assert_close(q2 * sign, q, atol=1e-9, rtol=0)
    assert (q2[:, 0] >= 0).all()


def test_quaternion_of_known_rotation():
    # 90 degrees about z maps x to y: R e_x = e_y, so the first column is the cuboid's x axis in world coordinates
    q = torch.tensor([math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)], dtype=D)
    R = G.quaternion_to_matrix(q)
    torch.testing.assert_close(R, torch.tensor([[0, -1, 0], [1, 0, 0], [0, 0, 1]], dtype=D), atol=1e-15, rtol=0)
    # unnormalised input is normalised first
    torch.testing.assert_close(G.quaternion_to_matrix(3 * q), R)


def test_local_world_round_trip():
    r, t, s = random_cuboids(B=2, M=3, seed=7)
    x = torch.rand(2, 11, 3, dtype=D)
    local = G.to_local(x, r, t)  # (B, N, M, 3)
    assert local.shape == (2, 11, 3, 3)
    back = G.to_world(local.permute(0, 2, 1, 3), r, t)  # (B, M, N, 3)
    torch.testing.assert_close(back, x[:, None].expand_as(back), atol=1e-14, rtol=0)
    # distances are preserved by the change of frame
    torch.testing.assert_close(local.norm(dim=-1), (x[:, :, None] - t[:, None]).norm(dim=-1))


# -------------------------------------------------------------------------------------------------
# Corners, meshes, area, volume
def test_corners_follow_the_bit_convention():
    r, t, s = random_cuboids(B=1, M=2, seed=8)
    c = G.corners(r, t, s)
    local = G.to_local(c.reshape(1, -1, 3), r, t).reshape(1, 2, 8, 2, 3)
    for m in range(2):
        own = local[0, m, :, m]  # corners of cuboid m in its own frame
        torch.testing.assert_close(own, G.CORNER_SIGNS.to(D) * s[0, m], atol=1e-14, rtol=0)


def test_cuboid_mesh_is_watertight_with_right_volume_and_area():
    trimesh = pytest.importorskip("trimesh")
    r, t, s = random_cuboids(B=1, M=4, seed=9)
    verts, faces, owner = G.cuboid_mesh_arrays(r[0].numpy(), t[0].numpy(), s[0].numpy())
    assert verts.shape == (32, 3) and faces.shape == (48, 3) and owner.tolist() == sum([[m] * 12 for m in range(4)], [])
    for m in range(4):
        part = trimesh.Trimesh(verts, faces[owner == m], process=True)
        assert part.is_watertight and part.is_winding_consistent
        assert part.volume > 0  # outward normals
        np.testing.assert_allclose(part.volume, G.volume(s[0, m]).item(), rtol=1e-12)
        np.testing.assert_allclose(part.area, G.surface_area(s[0, m]).item(), rtol=1e-12)
        # every face normal points away from the centre
        centres = part.triangles_center - t[0, m].numpy()
        assert np.all((part.face_normals * centres).sum(1) > 0)
    mesh = G.to_trimesh(r[0], t[0], s[0], index=[5, 6, 7, 8])
    assert len(mesh.faces) == 48 and mesh.visual.face_colors.shape == (48, 4)
    np.testing.assert_array_equal(mesh.visual.face_colors[0], G.index_colors(5))


def test_face_tables_triangles_lie_on_their_faces():
    s = torch.tensor([[[0.3, 0.2, 0.1]]], dtype=D)
    c = G.corners(torch.tensor([[[1.0, 0, 0, 0]]], dtype=D), torch.zeros(1, 1, 3, dtype=D), s)[0, 0].numpy()
    for tri in range(12):
        f = tri // 2
        axis, side = f // 2, (1 if f % 2 else -1)
        np.testing.assert_allclose(c[G.FACE_TRIANGLES[tri], axis], side * s[0, 0, axis].item())


def test_area_and_volume_formulas():
    s = torch.tensor([[0.5, 0.25, 0.125]], dtype=D)
    assert G.volume(s).item() == pytest.approx(1.0 * 0.5 * 0.25)
    assert G.surface_area(s).item() == pytest.approx(2 * (1 * 0.5 + 0.5 * 0.25 + 0.25 * 1))
    fa = G.face_areas(s)[0]
    torch.testing.assert_close(fa, torch.tensor([0.125, 0.125, 0.25, 0.25, 0.5, 0.5], dtype=D))
    torch.testing.assert_close(fa.sum(), G.surface_area(s)[0])


# -------------------------------------------------------------------------------------------------
# Samplers
def test_surface_samples_lie_on_the_surface():
    r, t, s = random_cuboids(B=2, M=3, seed=10)
    J = 500
    p = G.sample_surface(r, t, s, J)
    assert p.shape == (2, 3, J, 3)
    for m in range(3):
        local = G.to_local(p[:, m], r[:, m:m + 1], t[:, m:m + 1])[:, :, 0]  # (B, J, 3)
        ratio = (local.abs() / s[:, m, None]).amax(-1)
        torch.testing.assert_close(ratio, torch.ones_like(ratio), atol=1e-12, rtol=0)
        assert (local.abs() <= s[:, m, None] + 1e-12).all()


def test_volume_samples_lie_inside_and_are_uniform():
    r, t, s = random_cuboids(B=1, M=2, seed=11)
    J = 20000
    p = G.sample_volume(r, t, s, J)
    assert p.shape == (1, 2, J, 3)
    for m in range(2):
        local = G.to_local(p[:, m], r[:, m:m + 1], t[:, m:m + 1])[0, :, 0]  # (J, 3)
        u = local / s[0, m]
        assert (u.abs() <= 1).all()
        # uniform on [-1, 1]: mean 0 and variance 1/3 per axis (4 sigma bounds)
        assert (u.mean(0).abs() < 4 * math.sqrt(1 / 3 / J)).all()
        assert ((u.var(0) - 1 / 3).abs() < 0.02).all()


def test_surface_sample_face_shares_follow_area():
    s = torch.tensor([[[0.4, 0.1, 0.05], [0.2, 0.2, 0.2], [0.01, 0.3, 0.2]]], dtype=D)
    r = G.normalize_quaternion(torch.randn(1, 3, 4, dtype=D))
    t = torch.zeros(1, 3, 3, dtype=D)
    J = 997
    p, face = G.sample_surface(r, t, s, J, return_faces=True)
    expected = J * G.face_areas(s) / G.surface_area(s)[..., None]  # (1, M, 6)
    for m in range(3):
        counts = torch.bincount(face[0, m], minlength=6).to(D)
        assert counts.sum() == J
        # stratified: within two samples of the area share
        assert (counts - expected[0, m]).abs().max() < 2, (counts, expected[0, m])
        # and the face id says where the sample is: on face f, |local_axis| = s_axis on the right side
        local = G.to_local(p[:, m], r[:, m:m + 1], t[:, m:m + 1])[0, :, 0]
        f = face[0, m]
        axis, side = f // 2, (f % 2) * 2 - 1
        coord = local.gather(1, axis[:, None])[:, 0]
        torch.testing.assert_close(coord, side.to(D) * s[0, m, axis], atol=1e-12, rtol=0)


def test_samples_are_uniform_within_a_face():
    s = torch.tensor([[[0.3, 0.3, 0.3]]], dtype=D)
    r = torch.tensor([[[1.0, 0, 0, 0]]], dtype=D)
    p, face = G.sample_surface(r, torch.zeros(1, 1, 3, dtype=D), s, 60000, return_faces=True)
    on_top = p[0, 0][face[0, 0] == 5][:, :2] / 0.3  # uv of the +z face
    hist = torch.histc(on_top[:, 0], bins=10, min=-1, max=1)
    assert (hist / hist.mean() - 1).abs().max() < 0.12


def test_sampler_generator_makes_samples_reproducible():
    r, t, s = random_cuboids(B=1, M=2, seed=12)
    a = G.sample_surface(r, t, s, 50, generator=torch.Generator().manual_seed(3))
    b = G.sample_surface(r, t, s, 50, generator=torch.Generator().manual_seed(3))
    assert torch.equal(a, b)


# -------------------------------------------------------------------------------------------------
# Gradients
def _seeded(fn, seed=0):
    return lambda *args: fn(*args, generator=torch.Generator().manual_seed(seed))


def test_gradcheck_sample_surface():
    r, t, s = random_cuboids(B=1, M=2, seed=13)
    args = tuple(a.clone().requires_grad_(True) for a in (r, t, s))
    fn = _seeded(lambda r, t, s, generator: G.sample_surface(r, t, s, 16, generator=generator))
    assert torch.autograd.gradcheck(fn, args, eps=1e-6, atol=1e-6)


def test_gradcheck_sample_volume():
    r, t, s = random_cuboids(B=1, M=2, seed=14)
    args = tuple(a.clone().requires_grad_(True) for a in (r, t, s))
    fn = _seeded(lambda r, t, s, generator: G.sample_volume(r, t, s, 16, generator=generator))
    assert torch.autograd.gradcheck(fn, args, eps=1e-6, atol=1e-6)


@pytest.mark.parametrize("solid", [False, True])
def test_gradcheck_distance(solid):
    r, t, s = random_cuboids(B=1, M=2, seed=15)
    x = (torch.rand(1, 12, 3, dtype=D) - 0.5) * 0.8  # inside and outside points, away from ridges in general
    args = tuple(a.clone().requires_grad_(True) for a in (x, r, t, s))
    assert torch.autograd.gradcheck(lambda x, r, t, s: G.point_cuboid_distance(x, r, t, s, solid=solid), args,
                                    eps=1e-6, atol=1e-6)


@pytest.mark.parametrize("solid", [False, True])
def test_distance_gradients_finite_at_zero_distance(solid):
    r, t, s = random_cuboids(B=1, M=1, seed=16)
    R = G.quaternion_to_matrix(r)[0, 0].numpy()
    pts = special_local_points(s[0, 0].numpy(), np.random.default_rng(0))
    local = np.concatenate([pts["face"], pts["edge"], pts["corner"], pts["inside"], pts["centre"]])
    x = torch.tensor(world(local, R, t[0, 0].numpy()))[None].requires_grad_(True)
    rr, tt, ss = (a.clone().requires_grad_(True) for a in (r, t, s))
    d = G.point_cuboid_distance(x, rr, tt, ss, solid=solid)
    d.sum().backward()
    for g in (x.grad, rr.grad, tt.grad, ss.grad):
        assert torch.isfinite(g).all()


def test_distance_field_has_unit_gradient_outside():
    r, t, s = random_cuboids(B=1, M=1, seed=17)
    x = ((torch.rand(1, 300, 3, dtype=D) - 0.5) * 2).requires_grad_(True)
    d = G.point_cuboid_distance(x, r, t, s, solid=True)[0, :, 0]
    (g,) = torch.autograd.grad(d.sum(), x)
    out = d.detach() > 1e-6
    assert out.sum() > 100
    torch.testing.assert_close(g[0, out].norm(dim=-1), torch.ones(int(out.sum()), dtype=D))


# -------------------------------------------------------------------------------------------------
# Oriented bounding boxes
@pytest.mark.parametrize("seed", range(6))
def test_obb_of_box_corners_matches_trimesh(seed):
    """The corners of a random box: the PCA frame is the box's frame, so the box is the minimal one."""
    trimesh = pytest.importorskip("trimesh")
    r, t, s = random_cuboids(1, 1, seed + 20)
    pts = G.corners(r, t, s)[0]  # (1, 8, 3)
    q, c, h = G.oriented_bounding_box(pts)
    assert q.shape == (1, 4) and c.shape == (1, 3) and h.shape == (1, 3)
    _, extents = trimesh.bounds.oriented_bounds(pts[0].numpy())
    np.testing.assert_allclose(G.volume(h).item(), np.prod(extents), rtol=1e-6)
    np.testing.assert_allclose(sorted(2 * h[0].numpy()), sorted(extents), rtol=1e-6)
    np.testing.assert_allclose(G.volume(h).item(), G.volume(s).item(), rtol=1e-9)
    torch.testing.assert_close(c[0], t[0, 0], atol=1e-9, rtol=0)
    # the same box comes back: its frame's axes are the cuboid's axes up to sign and order
    overlap = (G.quaternion_to_matrix(q)[0].T @ G.quaternion_to_matrix(r)[0, 0]).abs()
    torch.testing.assert_close(overlap.max(0).values, torch.ones(3, dtype=D), atol=1e-9, rtol=0)


@pytest.mark.parametrize("seed", range(4))
def test_obb_of_sampled_boxes_against_trimesh(seed):
    """Surface samples of random boxes with distinct extents: the PCA-based box contains every point, is no
    smaller than trimesh's minimal-volume box and stays close to it (PCA of samples is noisy, so not exact)."""
    trimesh = pytest.importorskip("trimesh")
    g = torch.Generator().manual_seed(seed)
    r = G.normalize_quaternion(torch.randn(1, 1, 4, generator=g, dtype=D))
    t = torch.rand(1, 1, 3, generator=g, dtype=D) - 0.5
    s = ((0.1 + 0.2 * torch.rand(1, generator=g, dtype=D))
         * torch.tensor([1.0, 0.6, 0.3], dtype=D)[torch.randperm(3, generator=g)].reshape(1, 1, 3))
    pts = G.sample_surface(r, t, s, 4000, generator=g)[0]
    q, c, h = G.oriented_bounding_box(pts)
    assert G.points_inside(pts, q[:, None], c[:, None], h[:, None] * (1 + 1e-9)).all()
    _, extents = trimesh.bounds.oriented_bounds(pts[0].numpy())
    ratio = G.volume(h).item() / np.prod(extents)
    assert 1 - 1e-9 <= ratio <= 1.15, ratio


@pytest.mark.parametrize("seed", range(3))
def test_obb_of_a_point_cloud_contains_it_and_bounds_trimesh_from_above(seed):
    trimesh = pytest.importorskip("trimesh")
    g = torch.Generator().manual_seed(seed)
    pts = torch.randn(1, 200, 3, generator=g, dtype=D) * torch.tensor([0.4, 0.2, 0.05], dtype=D)
    q, c, h = G.oriented_bounding_box(pts)
    assert G.points_inside(pts, q[:, None], c[:, None], h[:, None] * (1 + 1e-9)).all()
    _, extents = trimesh.bounds.oriented_bounds(pts[0].numpy())
    assert G.volume(h).item() >= np.prod(extents) * (1 - 1e-9)


def test_obb_uses_candidate_frames():
    """With the box's own frame among the candidates, sampled points of a near-cube give back the cube exactly."""
    r, t, _ = random_cuboids(1, 1, 40)
    s = torch.tensor([[[0.2, 0.199, 0.198]]], dtype=D)  # PCA alone is ill-conditioned here
    pts = torch.cat([G.corners(r, t, s)[0, 0], G.sample_surface(r, t, s, 500)[0, 0]])[None]
    _, _, h_pca = G.oriented_bounding_box(pts)
    _, _, h = G.oriented_bounding_box(pts, candidate_frames=G.quaternion_to_matrix(r))
    np.testing.assert_allclose(G.volume(h).item(), G.volume(s).item(), rtol=1e-9)
    assert G.volume(h_pca).item() >= G.volume(h).item() * (1 - 1e-12)


def test_cuboids_bounding_box_of_aligned_neighbours_is_their_union():
    q = G.normalize_quaternion(torch.tensor([[[0.9, 0.1, -0.3, 0.2]]], dtype=D)).expand(1, 2, 4)
    R = G.quaternion_to_matrix(q[0, 0])
    s = torch.tensor([[[0.2, 0.1, 0.05], [0.1, 0.1, 0.05]]], dtype=D)
    # second cuboid touches the first along its +x face
    t = torch.stack([torch.zeros(3, dtype=D), R @ torch.tensor([0.3, 0.0, 0.0], dtype=D)])[None]
    bq, bt, bs = G.cuboids_bounding_box(q, t, s)
    np.testing.assert_allclose(G.volume(bs).item(), G.volume(s).sum().item(), rtol=1e-9)  # V_ratio = 1
    torch.testing.assert_close(bt[0], R @ torch.tensor([0.1, 0.0, 0.0], dtype=D), atol=1e-12, rtol=0)
    corners = G.corners(q, t, s).reshape(1, -1, 3)
    assert G.points_inside(corners, bq[:, None], bt[:, None], bs[:, None] * (1 + 1e-9)).all()


def test_cuboids_bounding_box_batched_groups():
    r, t, s = random_cuboids(B=4, M=3, seed=30)
    bq, bt, bs = G.cuboids_bounding_box(r, t, s)
    assert bq.shape == (4, 4) and bt.shape == (4, 3) and bs.shape == (4, 3)
    corners = G.corners(r, t, s).reshape(4, -1, 3)
    assert G.points_inside(corners, bq[:, None], bt[:, None], bs[:, None] * (1 + 1e-9)).all()
    # one group of one cuboid: the cuboid itself
    oq, ot, os_ = G.cuboids_bounding_box(r[:, :1], t[:, :1], s[:, :1])
    torch.testing.assert_close(G.volume(os_), G.volume(s[:, 0]))
    torch.testing.assert_close(ot, t[:, 0])


# -------------------------------------------------------------------------------------------------
# Colours and viewers
def test_index_colors_are_stable_and_distinct():
    c = G.index_colors(np.arange(128))
    assert c.shape == (128, 4) and c.dtype == np.uint8 and (c[:, 3] == 255).all()
    np.testing.assert_array_equal(G.index_colors([7, 7]), np.stack([c[7], c[7]]))
    assert len({tuple(x) for x in c[:32]}) == 32


# -------------------------------------------------------------------------------------------------
# Minimal-volume bounding boxes
def _twisted_pair(deg: float):
    a = math.radians(deg) / 2
    q = torch.tensor([[[1.0, 0, 0, 0], [math.cos(a), math.sin(a), 0, 0]]], dtype=D)  # about the shared x axis
    return q, torch.zeros(1, 2, 3, dtype=D), torch.tensor([[[0.3, 0.05, 0.05]] * 2], dtype=D)


def test_minimal_box_of_a_twisted_pair_is_the_octagonal_prisms_box():
    """Two equal square-section cuboids twisted by 45 degrees about their long axis: the union's cross-section
    is a regular octagon whose smallest bounding square has side 2 r cos(pi/8), r = 0.05 sqrt(2)."""
    q, t, s = _twisted_pair(45)
    _, _, h = G.cuboids_minimal_box(q, t, s)
    ratio = 2 * G.volume(s[0, 0]) / G.volume(h[0])
    assert float(ratio) == pytest.approx(1 / math.cos(math.pi / 8) ** 2, rel=1e-9)
    # the candidate-frame box sees no overlap at all
    _, _, h_old = G.cuboids_bounding_box(q, t, s)
    assert float(2 * G.volume(s[0, 0]) / G.volume(h_old[0])) == pytest.approx(1.0, rel=1e-9)


@pytest.mark.parametrize("seed", range(4))
def test_minimal_box_contains_the_points_and_is_no_larger_than_trimesh_or_a_rotation_search(seed):
    """Unions of two random cuboids: the box holds all 16 corners and its volume is at most trimesh's
    `oriented_bounds` and at most the best of 4000 random rotations (float64 brute force)."""
    trimesh = pytest.importorskip("trimesh")
    from scipy.spatial.transform import Rotation

    r, t, s = random_cuboids(1, 2, seed + 60)
    pts = G.corners(r, t, s)[0].reshape(-1, 3).numpy()
    q, c, h = G.minimal_bounding_box(pts)  # numpy in, numpy out, one set
    assert q.shape == (4,) and c.shape == (3,) and h.shape == (3,)
    assert G.points_inside(torch.as_tensor(pts)[None], torch.as_tensor(q)[None, None], torch.as_tensor(c)[None, None],
                           torch.as_tensor(h)[None, None] * (1 + 1e-9)).all()
    vol = float(np.prod(2 * h))
    _, extents = trimesh.bounds.oriented_bounds(pts)
    assert vol <= np.prod(extents) * (1 + 1e-9)
    brute = min(np.prod(np.ptp(pts @ R, 0)) for R in Rotation.random(4000, random_state=seed).as_matrix())
    assert vol <= brute * (1 + 1e-9)
    _, _, h_old = G.cuboids_bounding_box(r, t, s)
    assert vol <= G.volume(h_old).item() * (1 + 1e-9)


def test_minimal_box_keeps_a_shared_frame_on_ties():
    """Boxes that share a frame merge into a box in that frame (the first candidate wins a tie)."""
    q = G.normalize_quaternion(torch.tensor([[[0.9, 0.1, -0.3, 0.2]]], dtype=D)).expand(1, 2, 4)
    R = G.quaternion_to_matrix(q[0, 0])
    t = torch.stack([torch.zeros(3, dtype=D), R @ torch.tensor([0.3, 0.0, 0.0], dtype=D)])[None]
    s = torch.tensor([[[0.2, 0.1, 0.05], [0.1, 0.1, 0.05]]], dtype=D)
    bq, _, bs = G.cuboids_minimal_box(q, t, s)
    torch.testing.assert_close(G.quaternion_to_matrix(bq)[0], R, atol=1e-9, rtol=0)
    torch.testing.assert_close(bs[0], torch.tensor([0.3, 0.1, 0.05], dtype=D), atol=1e-9, rtol=0)


def test_assert_close_checks_shapes_before_values():
    """tests/common.assert_close refuses broadcastable values of another shape (numpy's assert_allclose would not)."""
    with pytest.raises(AssertionError, match=r"shape \(3,\), expected \(1, 3\)"):
        assert_close(np.zeros(3), np.zeros((1, 3)))
    with pytest.raises(AssertionError):
        assert_close(np.zeros(3), np.full(3, 1e-3), atol=1e-6)
    assert_close(torch.zeros(2, dtype=D), np.zeros(2))
