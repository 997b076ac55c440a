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


# -------------------------------------------------------------------------------------------------
# Finding data and checkpoints, the methods per shape (notebooks 08 and 09)
def test_finders_pick_the_test_split_and_the_two_checkpoints_of_a_category(tmp_path):
    import shutil

    from common import write_prepared

    from fine2coarse.checkpoints import list_checkpoints

    assert course.find_test_dataset(tmp_path / "none", "table") is None
    data = write_prepared(tmp_path / "data" / "tables", n_train=2, n_test=1)
    write_prepared(tmp_path / "data" / "a_train_only", n_train=2, n_test=0)  # sorted first, has no test split
    assert course.find_test_dataset(tmp_path / "data", "table") == data
    assert course.find_test_dataset(tmp_path / "data", "chair") is None

    shipped = course.checkpoints_dir()
    folder = tmp_path / "ckpts"
    folder.mkdir()
    assert course.find_models(folder, "chair") == (None, None)
    for name in ("chair.pt", "chair_fixed_count.pt", "table.pt"):
        shutil.copy(shipped / name, folder / name)
    f2c, fixed = course.find_models(folder, "chair")
    schedules = {c.path.name: c.schedule for c in list_checkpoints(folder)}
    assert f2c.name == "chair.pt" and schedules["chair.pt"] != "constant"
    assert fixed.name == "chair_fixed_count.pt" and schedules["chair_fixed_count.pt"] == "constant"
    assert course.find_models(folder, "table")[1] is None
    assert course.shipped("chair", folder, data) == (folder / "chair.pt", data)
    assert course.shipped("chair", folder, tmp_path / "data") is None  # no manifest.csv there
    assert course.shipped("human", folder, data) is None


def test_methods_of_scores_like_the_evaluation_table():
    """The f2c and baseline cuboids of course.methods_of are the ones `evaluate` scores (same Num, CD, IoU)."""
    from fine2coarse.data.dataset import PreparedDataset
    from fine2coarse.evaluate import LoadedCheckpoint, score_shape
    from fine2coarse.metrics import shape_metrics, shape_seed

    ds = PreparedDataset(course.shapes_dir())
    shape = ds.load(ds.records(split="test", category="chair")[0])
    model = LoadedCheckpoint(course.checkpoint("chair"))
    sets = course.methods_of(shape, model, "chair")
    assert list(sets) == ["single_box", "kmeans_obb", "f2c_unmerged", "f2c"]
    table = score_shape(shape, sets["f2c_unmerged"], model.cfg, "chair", seed=0)
    seed = shape_seed(0, shape["source"])
    for method in ("single_box", "kmeans_obb", "f2c"):
        assert shape_metrics(sets[method], shape, seed=seed) == table[method], method


def test_reference_abstraction_numbers_parts_consistently():
    a = course.reference_abstraction("chair", 0, 2000)
    b = course.reference_abstraction("chair", 1, 2000)
    assert len(a["points"]) == len(a["labels"]) == 2000 and len(a["names"]) == len(a["cuboids"])
    for ref in (a, b):  # one global index per piece name within a shape
        assert len(set(ref["cuboids"].index.tolist())) == len(ref["cuboids"])
    seat = [int(i) for i, n in zip(a["cuboids"].index, a["names"]) if n.startswith("seat")]
    assert seat and seat == [int(i) for i, n in zip(b["cuboids"].index, b["names"]) if n.startswith("seat")]


def test_lesson_network_is_the_shipped_checkpoint_or_an_untrained_cpu_network(tmp_path, capsys):
    import torch

    from fine2coarse.checkpoints import load_model
    from fine2coarse.config import preset

    model, cfg, meta, trained = course.lesson_network(course.checkpoints_dir(), "chair")
    shipped, _, _ = load_model(course.checkpoint("chair"))
    assert trained and meta["category"] == "chair"
    assert all(torch.equal(a, b) for a, b in zip(model.state_dict().values(), shipped.state_dict().values()))
    model, cfg, meta, trained = course.lesson_network(tmp_path, "chair")
    assert not trained and meta == {} and cfg.to_dict() == preset("cpu").to_dict()
    assert "UNTRAINED" in capsys.readouterr().out
    item, record, X, labels, names, ds = course.lesson_shape(course.shapes_dir(), "chair", 0, cfg)
    assert X.shape == (1, cfg.num_points, 3) and labels.shape == (cfg.num_points,) and record["split"] == "test"
    assert len(names) == len(record["part_names"].split("|")) and len(ds) == len(ds.records)


# -------------------------------------------------------------------------------------------------
# The checker of the implement-it exercises
def test_check_exercise_passes_the_package_function_and_names_what_a_wrong_one_gets_wrong(capsys):
    import numpy as np

    from fine2coarse.losses import abstraction_targets
    from fine2coarse.schedules import target_count

    rng = np.random.default_rng(0)
    cases = [(rng.uniform(0, 1, 50), 128.0, 7.0) for _ in range(3)]
    ref = lambda phi, a, b: target_count(phi, "half-cos", a, b)  # noqa: E731
    assert course.check_exercise(ref, ref, cases, fast=False) is True
    # cosine is not half-cos: it agrees at phi = 0 and 1 only.
    cosine = lambda phi, a, b: b + (a - b) * 0.5 * (np.cos(np.pi * phi) + 1)  # noqa: E731
    assert course.check_exercise(cosine, ref, cases, name="cosine", fast=False) is False
    out = capsys.readouterr().out
    assert "case 0 (50, 128, 7): max abs difference" in out and "3 of 3 cases differ" in out

    # Ties in L_abs: a top-k without a stable order picks other latents; a wrong shape is reported as such.
    logits = [(torch.tensor([[0.0, 1.0, 1.0, 1.0, -1.0]], dtype=torch.float64), 2)]
    assert course.check_exercise(abstraction_targets, abstraction_targets, logits, fast=False)
    last_ties = lambda x, k: torch.zeros_like(x).scatter_(-1, torch.tensor([[2, 3]]), 1.0)  # noqa: E731
    assert course.check_exercise(last_ties, abstraction_targets, logits, fast=False) is False
    assert course.check_exercise(lambda x, k: x[0], abstraction_targets, logits, fast=False) is False
    assert "shape (5,), expected (1, 5)" in capsys.readouterr().out

    # Non-numeric outputs (dicts) compare with ==; an exception in the learner's code is a failing case.
    assert course.check_exercise(lambda d: dict(d), lambda d: dict(d), [({1: 2},)], fast=False)
    assert course.check_exercise(lambda d: {1: 3}, lambda d: dict(d), [({1: 2},)], fast=False) is False
    assert course.check_exercise(lambda d: 1 / 0, lambda d: dict(d), [({1: 2},)], fast=False) is False
    assert "raised ZeroDivisionError" in capsys.readouterr().out


def test_check_exercise_on_a_stub_skips_or_in_test_mode_checks_the_reference(capsys):
    def stub(x):
        raise NotImplementedError

    assert course.check_exercise(stub, abs, [(-1.0,), (2.0,)], fast=False) is None
    assert "not written yet" in capsys.readouterr().out
    assert course.check_exercise(stub, abs, [(-1.0,), (2.0,)], fast=True) is True
    assert "checking the package's own function instead" in capsys.readouterr().out


def test_check_exercise_on_random_cuboids_tells_the_minimal_box_from_an_axis_aligned_one():
    """random_cuboid_set gives turned boxes; the V^ratio of an axis-aligned bounding box is not the package's."""
    import numpy as np

    from fine2coarse.merge import set_pair_ratios

    rng = np.random.default_rng(0)
    cases = [(course.random_cuboid_set(rng, 4), 0, k) for k in (1, 2, 3)]
    assert all(np.allclose(np.linalg.norm(c[0].rotation, axis=1), 1) for c in cases)
    ref = lambda c, i, j: float(set_pair_ratios(c, 0.0, [[i, j]])[0])  # noqa: E731

    def aabb_ratio(c, i, j):
        r, t, s = c.tensors(torch.float64)
        from fine2coarse.geometry import corners

        pts = corners(r, t, s)[0, [i, j]].reshape(-1, 3).numpy()
        return float((8 * np.prod(c.half_size[i]) + 8 * np.prod(c.half_size[j])) / np.prod(np.ptp(pts, 0)))

    assert course.check_exercise(ref, ref, cases, fast=False)
    assert course.check_exercise(aabb_ratio, ref, cases, fast=False) is False


def test_check_exercise_on_random_labelled_shapes_catches_a_vote_that_counts_unlabelled_points(capsys):
    import numpy as np

    from fine2coarse.downstream import cosegmentation

    rng = np.random.default_rng(0)
    names = ["seat", "back", "leg"]
    cases = [(course.random_labelled_shapes(rng, n, names), names) for n in (1, 4)]
    assert all((sh.labels == -1).any() and len(set(sh.cuboids.index)) == 5 for sh in cases[1][0])
    ref = lambda train, part_names: cosegmentation.vote_index_labels(train, part_names).label_of_key  # noqa: E731

    def unlabelled_votes_too(train, part_names):  # -1 counts as the last label: a classic slip
        votes = {}
        for sh in train:
            for label, m in zip(sh.labels, cosegmentation.nearest_cuboid(sh.points, sh.cuboids)):
                votes.setdefault(int(sh.cuboids.index[m]), np.zeros(len(part_names)))[label] += 1
        return {k: int(np.argmax(v)) for k, v in votes.items()}

    assert course.check_exercise(ref, ref, cases, fast=False)
    assert course.check_exercise(unlabelled_votes_too, ref, cases, fast=False) is False
    assert "values differ, e.g." in capsys.readouterr().out
