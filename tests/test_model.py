"""The network: encoder pieces against brute force, output shapes, heads, gradients, pruning, inference API."""

import numpy as np
import pytest
import torch

from fine2coarse import losses
from fine2coarse.checkpoints import load_model
from fine2coarse.config import preset
from fine2coarse.encoder import FourierEmbedding, furthest_point_sampling, k_nearest_neighbours
from fine2coarse.inference import predict, predict_cuboid_sets
from fine2coarse.model import TRANSLATION_RANGE, build_model


def cloud(B=2, P=256, seed=0):
    return torch.rand(B, P, 3, generator=torch.Generator().manual_seed(seed)) - 0.5


def test_fps_matches_a_brute_force_loop_and_is_permutation_invariant():
    pts = cloud(2, 60)
    idx = furthest_point_sampling(pts, 10)
    for b in range(2):
        p = pts[b].double().numpy()
        chosen = [int(np.argmax(((p - p.mean(0)) ** 2).sum(1)))]
        for _ in range(9):
            d = np.min(((p[:, None] - p[chosen][None]) ** 2).sum(-1), 1)
            chosen.append(int(np.argmax(d)))
        assert idx[b].tolist() == chosen
    perm = torch.randperm(60)
    idx_p = furthest_point_sampling(pts[:, perm], 10)
    assert torch.equal(pts[:, perm][0, idx_p[0]], pts[0, idx[0]])
    start = furthest_point_sampling(pts, 5, start=torch.tensor([3, 7]))
    assert start[:, 0].tolist() == [3, 7]
    with pytest.raises(ValueError, match="centres"):
        furthest_point_sampling(pts, 61)


def test_knn_matches_brute_force_and_includes_the_centre():
    pts = cloud(1, 50)
    centres = pts[:, :4]
    nn = k_nearest_neighbours(centres, pts, 5)
    d = ((centres[0, :, None] - pts[0][None]) ** 2).sum(-1)
    for c in range(4):
        assert set(nn[0, c].tolist()) == set(torch.argsort(d[c])[:5].tolist())
        assert c in nn[0, c].tolist()


def test_fourier_embedding():
    emb = FourierEmbedding(8)
    x = torch.tensor([[0.25, 0.0, -0.5]])
    y = emb(x)
    assert y.shape == (1, 51) and emb.out_dim == 51
    assert y[0, :3].tolist() == x[0].tolist()
    # sin(2^k pi x) for axis 0, k = 1: sin(2 pi 0.25) = 1
    assert y[0, 3 + 1].item() == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize("arch", ["two_vits", "single_vit", "no_latents"])
def test_output_shapes_and_ranges(arch):
    cfg = preset("smoke").replace(architecture=arch)
    if arch == "no_latents":
        cfg = cfg.replace(kappa_max=cfg.num_centres)
    model = build_model(cfg).eval()
    out = model(cloud(3, cfg.num_points))
    M = cfg.kappa_max
    assert out["rotation"].shape == (3, M, 4) and out["translation"].shape == (3, M, 3)
    assert out["half_size"].shape == (3, M, 3) and out["existence"].shape == (3, M)
    assert out["existence_logit"].shape == (3, M) and out["index"].tolist() == list(range(M))
    torch.testing.assert_close(out["rotation"].norm(dim=-1), torch.ones(3, M))
    assert (out["half_size"] >= cfg.min_half_size).all()
    assert (out["translation"].abs() <= TRANSLATION_RANGE).all()
    torch.testing.assert_close(out["existence"], torch.sigmoid(out["existence_logit"]))


def test_no_latents_requires_one_cuboid_per_centre():
    with pytest.raises(ValueError, match="num_centres"):
        build_model(preset("smoke").replace(architecture="no_latents"))


def test_heads_start_at_the_identity_rotation_and_deterministic_eval():
    cfg = preset("smoke")
    model = build_model(cfg).eval()
    assert model.heads.rotation.bias.tolist() == [1.0, 0.0, 0.0, 0.0]
    x = cloud(2, cfg.num_points)
    out = model(x)
    assert (out["rotation"][..., 0] > 0.9).all()  # close to (1, 0, 0, 0)
    out2 = model(x)
    assert torch.equal(out["translation"], out2["translation"])


def _loss(model, cfg, x):
    pred = model(x)
    return losses.total_loss(pred, x, x, cfg, count=cfg.kappa_max // 2)["loss"]


def test_gradients_reach_every_head_the_latents_and_the_encoder():
    cfg = preset("smoke")
    model = build_model(cfg).train()
    x = cloud(2, cfg.num_points)
    _loss(model, cfg, x).backward()
    for name in ("heads.rotation.weight", "heads.translation.weight", "heads.half_size.weight",
                 "heads.existence.0.weight", "latents", "encoder.local_mlp.0.weight",
                 "encoder.centre_embedding.weight", "vit1.blocks.0.attn.qkv.weight", "vit1.blocks.0.attn.q_bias",
                 "vit2.blocks.0.mlp.0.weight"):
        p = dict(model.named_parameters())[name]
        assert p.grad is not None and p.grad.abs().sum() > 0, name
    assert (model.latents.grad.abs().sum(-1) > 0).all()  # every latent


def test_pruned_latents_cost_nothing_and_get_no_gradient():
    cfg = preset("smoke")
    model = build_model(cfg).train()
    keep = torch.ones(cfg.kappa_max, dtype=torch.bool)
    keep[[1, 4, 5]] = False
    assert model.prune(keep) == cfg.kappa_max - 3
    x = cloud(2, cfg.num_points)
    model.eval()
    out = model(x)
    assert out["index"].tolist() == [i for i in range(cfg.kappa_max) if i not in (1, 4, 5)]
    assert out["existence"].shape == (2, cfg.kappa_max - 3)
    # changing a pruned latent changes nothing
    with torch.no_grad():
        model.latents[4] += 5.0
    torch.testing.assert_close(model(x)["translation"], out["translation"])
    model.train()
    model.zero_grad()
    _loss(model, cfg, x).backward()
    g = model.latents.grad
    assert (g[[1, 4, 5]] == 0).all() and (g[[0, 2, 3]].abs().sum(-1) > 0).all()
    # a second pruning works on the active positions
    model.prune(torch.tensor([True] * (cfg.kappa_max - 4) + [False]))
    assert model.active_index().tolist()[-1] == cfg.kappa_max - 2
    with pytest.raises(ValueError, match="active"):
        model.prune(torch.ones(3, dtype=torch.bool))


def test_checkpoint_round_trip_and_inference_api(tmp_path):
    cfg = preset("smoke")
    model = build_model(cfg)
    model.prune(torch.tensor([i % 3 != 0 for i in range(cfg.kappa_max)]))
    path = tmp_path / "m.pt"
    torch.save({"model": model.state_dict(), "config": cfg.to_dict(), "epoch": 3, "meta": {"category": "table"}}, path)
    loaded, cfg2, meta = load_model(path)
    assert cfg2 == cfg and meta["category"] == "table" and meta["epoch"] == 3
    assert torch.equal(loaded.active, model.active) and not loaded.training
    x = cloud(2, cfg.num_points)
    model.eval()
    out = predict(loaded, x)
    torch.testing.assert_close(out["half_size"], model(x)["half_size"])
    assert out["index"].tolist() == model.active_index().tolist()
    pts = [x[0].numpy(), np.random.rand(100, 3).astype(np.float32) - 0.5]
    sets = predict_cuboid_sets(loaded, pts, sources=["a", "b"], centers=[np.ones(3), np.zeros(3)], scales=[2.0, 1.0])
    assert len(sets) == 2 and len(sets[0]) == int(model.active.sum())
    assert sets[0].source == "a" and sets[0].scale == 2.0 and sets[0].index.tolist() == out["index"].tolist()
    np.testing.assert_allclose(sets[0].translation, out["translation"][0].numpy(), atol=1e-6)
    with pytest.raises(FileNotFoundError):
        load_model(tmp_path / "missing.pt")
    (tmp_path / "bad.pt").write_text("not a checkpoint")
    with pytest.raises(ValueError, match="checkpoint"):
        load_model(tmp_path / "bad.pt")


def test_paper_preset_builds_and_runs_one_forward():
    cfg = preset("paper")
    model = build_model(cfg).eval()
    with torch.no_grad():
        out = model(cloud(1, cfg.num_points))
    assert out["existence"].shape == (1, 128)
