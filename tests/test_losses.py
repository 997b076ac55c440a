"""Loss terms against float64 brute-force loops on tiny inputs, gradients, chunking, analytic vs sampled."""

import math

import common
import pytest
import torch

from fine2coarse import geometry, losses
from fine2coarse.config import preset

D = torch.float64


def random_cuboids(B, M, seed=0, dtype=D, device="cpu"):
    """Random cuboids (common.random_cuboids) with the smaller half sizes of these tests, 0.03..0.18."""
    return common.random_cuboids(B, M, seed, dtype, half_size=(0.03, 0.18), device=device)


# -------------------------------------------------------------------------------------------------
# brute-force references (explicit loops, float64)
def brute_delta_p(prim, X):
    B, M, J, _ = prim.shape
    out = torch.zeros(B, M, J, dtype=D)
    for b in range(B):
        for m in range(M):
            for j in range(J):
                out[b, m, j] = min(float((X[b, i] - prim[b, m, j]).norm()) for i in range(X.shape[1]))
    return out


def brute_delta_x(prim, X):
    B, M, J, _ = prim.shape
    out = torch.zeros(B, X.shape[1], M, dtype=D)
    for b in range(B):
        for i in range(X.shape[1]):
            for m in range(M):
                out[b, i, m] = min(float((X[b, i] - prim[b, m, j]).norm()) for j in range(J))
    return out


def brute_eq1(prim, X, gamma, size):
    B, M, J, _ = prim.shape
    d = brute_delta_p(prim, X)
    return torch.tensor([sum(size[b, m] / J * sum(gamma[b, m] * d[b, m, j] for j in range(J)) for m in range(M))
                         for b in range(B)], dtype=D)


def brute_eq3(dist, gamma):
    B, N, M = dist.shape
    out = []
    for b in range(B):
        total = 0.0
        for i in range(N):
            order = sorted(range(M), key=lambda m: (float(dist[b, i, m]), m))
            none_closer = 1.0
            for m in order:
                total += float(dist[b, i, m]) * float(gamma[b, m]) * none_closer
                none_closer *= 1.0 - float(gamma[b, m])
        out.append(total / N)
    return torch.tensor(out, dtype=D)


# -------------------------------------------------------------------------------------------------
def test_sample_distances_match_brute_force_and_chunking(device):
    g = torch.Generator().manual_seed(1)
    prim = torch.rand(2, 3, 5, 3, generator=g, dtype=D) - 0.5
    X = torch.rand(2, 7, 3, generator=g, dtype=D) - 0.5
    dp, dx = losses.sample_distances(prim.to(device), X.to(device))
    common.assert_close(dp, brute_delta_p(prim, X), rtol=1e-10, atol=1e-12)
    common.assert_close(dx, brute_delta_x(prim, X), rtol=1e-10, atol=1e-12)
    # chunks of a single point row give the same answer
    dp1, dx1 = losses.sample_distances(prim.to(device), X.to(device), chunk_elements=1)
    torch.testing.assert_close(dp1, dp)
    torch.testing.assert_close(dx1, dx)


def test_sample_distances_gradient_equals_gradient_of_the_min():
    g = torch.Generator().manual_seed(2)
    prim = (torch.rand(1, 2, 4, 3, generator=g, dtype=D) - 0.5).requires_grad_()
    X = torch.rand(1, 6, 3, generator=g, dtype=D) - 0.5
    w_p = torch.rand(1, 2, 4, generator=g, dtype=D)
    w_x = torch.rand(1, 6, 2, generator=g, dtype=D)
    dp, dx = losses.sample_distances(prim, X)
    (ga,) = torch.autograd.grad((dp * w_p).sum() + (dx * w_x).sum(), prim)
    # the reference: differentiate through min of the full distance tensor
    full = (X[:, None, None, :, :] - prim[:, :, :, None, :]).norm(dim=-1)  # (B, M, J, N)
    ref = (full.min(-1).values * w_p).sum() + (full.min(2).values.transpose(1, 2) * w_x).sum()
    (gb,) = torch.autograd.grad(ref, prim)
    torch.testing.assert_close(ga, gb)


def test_primitives_to_points_eq1_brute_force(device):
    g = torch.Generator().manual_seed(3)
    prim = torch.rand(2, 3, 4, 3, generator=g, dtype=D) - 0.5
    X = torch.rand(2, 6, 3, generator=g, dtype=D) - 0.5
    gamma = torch.rand(2, 3, generator=g, dtype=D)
    size = torch.rand(2, 3, generator=g, dtype=D)
    got = losses.primitives_to_points(*(a.to(device) for a in (prim, X, gamma, size)))
    common.assert_close(got, brute_eq1(prim, X, gamma, size), rtol=1e-10, atol=1e-12)


def test_points_to_primitives_eq3_sort_and_exclusive_cumprod(device):
    g = torch.Generator().manual_seed(4)
    dist = torch.rand(2, 9, 5, generator=g, dtype=D)
    gamma = torch.rand(2, 5, generator=g, dtype=D)
    common.assert_close(losses.points_to_primitives(dist.to(device), gamma.to(device)), brute_eq3(dist, gamma),
                        rtol=1e-10, atol=1e-12)
    # a hand-checked case: distances (1, 2), gammas (0.5, 1) -> 0.5*1 + (1-0.5)*1*2 = 1.5
    d = torch.tensor([[[2.0, 1.0]]], dtype=D)
    gm = torch.tensor([[1.0, 0.5]], dtype=D)
    assert losses.points_to_primitives(d, gm).item() == pytest.approx(1.5)


def test_eq3_cuboid_with_zero_existence_contributes_nothing():
    g = torch.Generator().manual_seed(5)
    dist = torch.rand(1, 6, 4, generator=g, dtype=D)
    gamma = torch.rand(1, 4, generator=g, dtype=D)
    gamma0 = torch.cat([gamma, torch.zeros(1, 1, dtype=D)], 1)
    dist0 = torch.cat([dist, torch.zeros(1, 6, 1, dtype=D)], 2)  # the closest of all, but gamma = 0
    torch.testing.assert_close(losses.points_to_primitives(dist0, gamma0), losses.points_to_primitives(dist, gamma))


def test_gradcheck_loss_terms_double():
    g = torch.Generator().manual_seed(6)
    dist = torch.rand(1, 4, 3, generator=g, dtype=D).requires_grad_()
    gamma = (0.1 + 0.8 * torch.rand(1, 3, generator=g, dtype=D)).requires_grad_()
    assert torch.autograd.gradcheck(losses.points_to_primitives, (dist, gamma))
    prim = (torch.rand(1, 2, 3, 3, generator=g, dtype=D) - 0.5).requires_grad_()
    X = torch.rand(1, 5, 3, generator=g, dtype=D) - 0.5
    size = torch.rand(1, 2, generator=g, dtype=D).requires_grad_()
    assert torch.autograd.gradcheck(lambda p, gm, s: losses.primitives_to_points(p, X, gm, s),
                                    (prim, gamma[:, :2], size))
    logits = torch.randn(2, 5, generator=g, dtype=D).requires_grad_()
    assert torch.autograd.gradcheck(lambda z: losses.abstraction_loss(z, 2), (logits,))


def test_abstraction_targets_top_count_and_deterministic_ties():
    z = torch.tensor([[0.5, 2.0, -1.0, 2.0, 0.5]])
    assert losses.abstraction_targets(z, 2).tolist() == [[0, 1, 0, 1, 0]]
    # a tie at the boundary goes to the lower position
    assert losses.abstraction_targets(z, 3).tolist() == [[1, 1, 0, 1, 0]]
    assert losses.abstraction_targets(torch.zeros(1, 4), 2).tolist() == [[1, 1, 0, 0]]
    assert losses.abstraction_targets(z, 9).sum() == 5
    assert losses.abstraction_targets(z, 0).sum() == 0


def test_abstraction_loss_is_bce_summed_over_cuboids():
    z = torch.tensor([[1.0, -2.0, 0.3]], dtype=D)
    gam = torch.sigmoid(z)[0]
    t = [1.0, 0.0, 1.0]  # top-2: positions 0 and 2
    ref = sum(-ti * math.log(g) - (1 - ti) * math.log(1 - g) for ti, g in zip(t, gam.tolist()))
    assert losses.abstraction_loss(z, 2).item() == pytest.approx(ref)


def test_samples_per_cuboid_keeps_density():
    assert losses.samples_per_cuboid(4096, 128) == 32
    assert losses.samples_per_cuboid(4096, 7) == 586
    assert losses.samples_per_cuboid(10, 20, minimum=6) == 6


@pytest.mark.parametrize("mode", ["normalized", "raw"])
def test_reconstruction_term_brute_force_with_J_from_active_count(mode):
    """The whole L_surf / L_vol path against brute force, for two active counts (J changes)."""
    cfg = preset("smoke").replace(primitive_samples=12, min_samples_per_cuboid=2, primitive_size_weight=mode)
    X = torch.rand(1, 6, 3, generator=torch.Generator().manual_seed(7), dtype=D) - 0.5
    for M in (2, 4):
        J = losses.samples_per_cuboid(cfg.primitive_samples, M, cfg.min_samples_per_cuboid)
        assert J == 12 // M
        r, t, s = random_cuboids(1, M, seed=M)
        gamma = torch.rand(1, M, generator=torch.Generator().manual_seed(9), dtype=D)
        for kind, sampler, sizer in (("surf", geometry.sample_surface, geometry.surface_area),
                                     ("vol", geometry.sample_volume, geometry.volume)):
            out = losses.reconstruction_term(kind, r, t, s, gamma, X, J, cfg.alpha, cfg.beta, "sampled", mode,
                                             generators=[torch.Generator().manual_seed(11)])
            prim = sampler(r, t, s, J, generator=torch.Generator().manual_seed(11))
            assert prim.shape == (1, M, J, 3)
            size = sizer(s)
            if mode == "normalized":
                size = size / size.sum()
            p2x = brute_eq1(prim, X, gamma, size)
            x2p = brute_eq3(brute_delta_x(prim, X), gamma)
            torch.testing.assert_close(out["p_to_x"], p2x)
            torch.testing.assert_close(out["x_to_p"], x2p)
            torch.testing.assert_close(out["total"], cfg.alpha * p2x + cfg.beta * x2p)


def test_analytic_is_a_lower_bound_of_sampled_and_the_limit():
    r, t, s = random_cuboids(1, 3, seed=12)
    X = torch.rand(1, 50, 3, generator=torch.Generator().manual_seed(13), dtype=D) - 0.5
    for kind, sampler, solid in (("surf", geometry.sample_surface, False), ("vol", geometry.sample_volume, True)):
        exact = geometry.point_cuboid_distance(X, r, t, s, solid=solid)
        errs = []
        for J in (64, 4096):
            prim = sampler(r, t, s, J, generator=torch.Generator().manual_seed(J))
            sampled = losses.sample_distances(prim, X)[1]
            assert (sampled >= exact - 1e-9).all()
            errs.append(float((sampled - exact).mean()))
        assert errs[1] < errs[0] and errs[1] < 0.01


def test_total_loss_terms_and_weights():
    cfg = preset("smoke")
    r, t, s = random_cuboids(2, 4, seed=14, dtype=torch.float32)
    logit = torch.randn(2, 4)
    pred = {"rotation": r, "translation": t, "half_size": s, "existence_logit": logit,
            "existence": torch.sigmoid(logit)}
    X = torch.rand(2, 32, 3) - 0.5
    out = losses.total_loss(pred, X, X, cfg, count=2)
    assert set(out) >= {"loss", "L_surf", "L_vol", "L_abs", "surf_p_to_x", "surf_x_to_p", "vol_p_to_x", "vol_x_to_p"}
    ref = cfg.lambda_vol * out["L_vol"] + cfg.lambda_surf * out["L_surf"] + cfg.lambda_abs * out["L_abs"]
    torch.testing.assert_close(out["loss"], ref)
    torch.testing.assert_close(out["L_surf"], cfg.alpha * out["surf_p_to_x"] + cfg.beta * out["surf_x_to_p"])


def test_surface_only_loss_prefers_thin_cuboids():
    """The paper's ablation: without L_vol a flat cuboid covering a solid box's surface is as good as the box."""
    box_t = torch.zeros(1, 1, 3, dtype=D)
    box_s = torch.tensor([[[0.2, 0.2, 0.2]]], dtype=D)
    q = torch.tensor([[[1.0, 0, 0, 0]]], dtype=D)
    g = torch.Generator().manual_seed(15)
    XS = geometry.sample_surface(q, box_t, box_s, 2000, generator=g)[0]
    XV = geometry.sample_volume(q, box_t, box_s, 2000, generator=g)[0]
    # six thin plates on the faces of the box versus the solid box itself
    plates_t, plates_s = [], []
    for axis in range(3):
        for side in (-1, 1):
            tt = [0.0, 0.0, 0.0]
            tt[axis] = side * 0.2
            ss = [0.2, 0.2, 0.2]
            ss[axis] = 0.005
            plates_t.append(tt), plates_s.append(ss)
    pt, ps = torch.tensor([plates_t], dtype=D), torch.tensor([plates_s], dtype=D)
    pq = q.expand(1, 6, 4)

    def terms(r, t, s):
        M = s.shape[1]
        gam = torch.ones(1, M, dtype=D)
        gens = [torch.Generator().manual_seed(16)]
        # normalised S_m: the mean distance per sample, whatever the total area of the plates
        surf = losses.reconstruction_term("surf", r, t, s, gam, XS, 1200 // M, 1.2, 0.8, "analytic", "normalized", gens)
        vol = losses.reconstruction_term("vol", r, t, s, gam, XV, 1200 // M, 1.2, 0.8, "analytic", "normalized", gens)
        return surf["total"].item(), vol["total"].item()

    surf_box, vol_box = terms(q, box_t, box_s)
    surf_plates, vol_plates = terms(pq, pt, ps)
    assert surf_plates < surf_box + 0.01  # the surface loss cannot tell the hollow plates from the solid box
    assert vol_plates > 2.5 * vol_box  # the volume loss can
