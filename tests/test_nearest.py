"""Nearest target point of every cuboid sample (Eq. 2): the CPU k-d tree path against brute force."""

import torch

from fine2coarse import losses


def test_kdtree_and_matrix_paths_find_the_brute_force_nearest_point(monkeypatch):
    g = torch.Generator().manual_seed(3)
    prim = torch.rand(3, 5, 7, 3, generator=g, dtype=torch.float64) - 0.5
    x = torch.rand(3, 200, 3, generator=g, dtype=torch.float64) - 0.5
    brute = ((prim.reshape(3, 35, 1, 3) - x[:, None]) ** 2).sum(-1).argmin(-1)
    for mode in ("kdtree", "matmul"):
        monkeypatch.setattr(losses, "CPU_NEAREST", mode)
        nearest_x, nearest_j = losses.nearest_indices(prim, x, x_to_p=True, chunk_elements=512)
        assert torch.equal(nearest_x, brute), mode
        brute_j = ((x[:, :, None, None] - prim[:, None]) ** 2).sum(-1).argmin(-1)
        assert torch.equal(nearest_j, brute_j)
    # the distances built on them are differentiable in the samples
    prim.requires_grad_(True)
    delta_p, _ = losses.sample_distances(prim, x, x_to_p=False)
    delta_p.sum().backward()
    assert prim.grad is not None and torch.isfinite(prim.grad).all()
