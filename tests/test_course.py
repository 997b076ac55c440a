"""The course's helpers: attention weights from the ViT, data paths through the package, cached small runs."""

from __future__ import annotations

import json

import pytest
import torch

from fine2coarse import course
from fine2coarse.config import preset
from fine2coarse.transformer import ViT


def test_attention_weights_reproduce_the_output_in_double():
    """return_weights: the explicit softmax(q k^T / sqrt d) v equals scaled_dot_product_attention, and the normal
    path is unchanged by the keyword (same tensor bit for bit as before the call)."""
    torch.manual_seed(0)
    vit = ViT(width=24, layers=3, heads=4, mlp_ratio=2.0).double()
    x = torch.randn(2, 7, 24, dtype=torch.float64)
    plain = vit(x)
    out, maps = vit(x, return_weights=True)
    assert torch.allclose(out, plain, atol=1e-12, rtol=0)
    assert len(maps) == 3 and maps[0].shape == (2, 4, 7, 7)
    for w in maps:
        assert torch.allclose(w.sum(-1), torch.ones(2, 4, 7, dtype=torch.float64))
        assert (w >= 0).all()
    # Brute force for the first layer: the weights from q and k by hand.
    blk = vit.blocks[0]
    h = blk.norm1(x)
    a = blk.attn
    inner = a.head_dim * a.heads
    q = h @ a.qkv.weight[:inner].T + a.q_bias
    k = h @ a.qkv.weight[inner:2 * inner].T
    q = q.view(2, 7, a.heads, a.head_dim).transpose(1, 2)
    k = k.view(2, 7, a.heads, a.head_dim).transpose(1, 2)
    ref = torch.softmax(q @ k.transpose(-1, -2) / a.head_dim ** 0.5, -1)
    assert torch.allclose(maps[0], ref, atol=1e-12, rtol=0)
    assert torch.equal(vit(x), plain)


def test_resolve_fails_loudly_on_a_missing_path(tmp_path):
    with pytest.raises(FileNotFoundError, match="nowhere"):
        course.resolve(tmp_path / "nowhere", tmp_path)
    assert course.resolve(None, tmp_path) == tmp_path
    assert (course.shapes_dir() / "manifest.csv").is_file()


def test_cached_run_reads_a_matching_cache_and_ignores_another_config(tmp_path, monkeypatch):
    cfg = preset("smoke")
    stored = {"config": cfg.to_dict(), "category": "chair", "log": [{"epoch": 0, "mean_cuboids": 3.0}],
              "result": {"x": 1}}
    (tmp_path / "run.json").write_text(json.dumps(stored))
    trained = []
    monkeypatch.setattr("fine2coarse.train.train", lambda *a, **k: trained.append(a))
    monkeypatch.setattr(course, "outputs_dir", lambda name: tmp_path / name)
    got = course.cached_run("run", cfg, "chair", tmp_path)
    assert got["cached"] and got["log"] == stored["log"] and not trained
    # Another configuration (or another category) must not be answered from the cache.
    with pytest.raises(Exception):
        course.cached_run("run", cfg.override(["epochs=5"]), "chair", tmp_path)
    assert trained, "a different configuration trains again"
