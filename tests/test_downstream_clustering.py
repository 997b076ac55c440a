"""Clustering and retrieval on gamma-weighted cuboid parameters over the global slots."""

import numpy as np
import pytest
import torch
from downstream_helpers import box_shape, four_legged_chair, generated_part_boxes, label_rank_index, pedestal_chair

from fine2coarse.cuboids import CuboidSet
from fine2coarse.downstream import clustering as cl
from fine2coarse.downstream import retrieval as rt


def _two_subtypes(n_each=8, seed=0):
    rng = np.random.default_rng(seed)
    sets, subtypes = [], []
    for k in range(2 * n_each):
        kind = "four_legs" if k % 2 == 0 else "pedestal"
        parts = four_legged_chair(rng) if kind == "four_legs" else pedestal_chair(rng)
        _, _, cub = box_shape(parts, n=200, seed=k, source=f"{kind}_{k}")
        cub.existence = rng.uniform(0.7, 1.0, len(cub))
        sets.append(cub)
        subtypes.append(kind)
    return sets, subtypes


def test_feature_layout_over_global_slots():
    q = np.array([[-0.5, 0.5, 0.5, 0.5], [1, 0, 0, 0]])
    cub = CuboidSet(q, [[1, 2, 3], [4, 5, 6]], [[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]], [0.5, 1.0], [7, 2], source="a")
    f = cl.shape_feature(cub, slots=np.array([2, 5, 7])).reshape(3, 10)
    assert np.allclose(f[0], [1, 0, 0, 0, 4, 5, 6, 0.4, 0.5, 0.6])  # slot 2
    assert np.allclose(f[1], 0)  # slot 5: no cuboid
    assert np.allclose(f[2], 0.5 * np.r_[[0.5, -0.5, -0.5, -0.5], [1, 2, 3], [0.1, 0.2, 0.3]])  # w >= 0, times gamma
    g = cl.shape_feature(cub, slots=np.array([2, 5, 7]), append_existence=True, canonical=False).reshape(3, 11)
    assert g[2, -1] == 0.5 and g[1, -1] == 0
    feats, slots = cl.shape_features([cub, cub.subset([1])])
    assert slots.tolist() == [2, 7] and feats.shape == (2, 20) and np.allclose(feats[1, 10:], 0)


def test_two_sub_types_cluster_into_them():
    sets, subtypes = _two_subtypes()
    res = cl.cluster_shapes(sets, k=2, subtypes=subtypes)
    assert res.purity == 1.0 and res.adjusted_rand == pytest.approx(1.0)
    d = res.to_dict()
    assert len(d["clusters"]) == 2 and {s["subtype"] for s in d["shapes"]} == set(subtypes)
    # k = 5 splits further but stays pure; purity is only meaningful next to ARI / NMI.
    res5 = cl.cluster_shapes(sets, k=5, subtypes=subtypes)
    assert res5.purity == 1.0 and res5.adjusted_rand < 1.0


def test_purity_hand_value():
    assert cl.purity([0, 0, 0, 1, 1], ["a", "a", "b", "b", "b"]) == pytest.approx(4 / 5)
    assert cl.purity([0, 0, 1], ["a", "", "a"]) == 1.0  # unknown sub-types are left out
    with pytest.raises(ValueError, match="no shape has a known sub-type"):
        cl.purity([0, 1], ["", ""])


def test_retrieval_finds_the_same_sub_type():
    sets, subtypes = _two_subtypes()
    res = rt.retrieve(sets, k=5, subtypes=subtypes)
    assert res.precision == 1.0
    assert res.chance == pytest.approx(7 / 15)
    assert all(q not in row for q, row in zip(res.queries, res.neighbours))
    first = res.to_dict()["queries"][0]
    assert first["source"] == sets[0].source and len(first["neighbours"]) == 5


def test_nearest_neighbours_against_brute_force():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(12, 7))
    nn, dist = rt.nearest_neighbours(X, k=3, queries=[0, 5])
    for row, d, q in zip(nn, dist, [0, 5]):
        ref = sorted((np.linalg.norm(X[q] - X[j]), j) for j in range(12) if j != q)[:3]
        assert row.tolist() == [j for _, j in ref] and np.allclose(d, [v for v, _ in ref])


def test_bad_inputs_give_clear_errors():
    empty = CuboidSet(np.zeros((0, 4)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0), source="e.obj")
    with pytest.raises(ValueError, match="e.obj.*empty"):
        cl.shape_feature(empty, np.array([0]))
    dup = CuboidSet([[1, 0, 0, 0]] * 2, np.zeros((2, 3)), np.ones((2, 3)), [1, 1], [3, 3], source="m.json")
    with pytest.raises(ValueError, match="m.json.*global index 3.*unmerged"):
        cl.shape_features([dup])
    sets, _ = _two_subtypes(2)
    with pytest.raises(ValueError, match="k = 9"):
        cl.cluster_shapes(sets, k=9)
    with pytest.raises(ValueError, match="k = 4 must be between 1 and the number of other shapes"):
        rt.retrieve(sets, k=4)
    with pytest.raises(ValueError, match="collection is empty"):
        cl.shape_features([])


def test_generated_airliners_and_fighters_cluster_into_their_sub_types():
    sets, subtypes = [], []
    for i in range(18):  # sub-types cycle airliner, fighter, light; keep the first two
        if i % 3 == 2:
            continue
        _, _, part_names, names, cub, subtype = generated_part_boxes("airplane", i, num_points=2000)
        cub.index = label_rank_index(cub, names, part_names)
        sets.append(cub)
        subtypes.append(subtype)
    assert set(subtypes) == {"airliner", "fighter"}
    res = cl.cluster_shapes(sets, k=2, subtypes=subtypes)
    assert res.purity == 1.0 and res.adjusted_rand == pytest.approx(1.0)
    assert rt.retrieve(sets, k=3, subtypes=subtypes).precision > 0.85


def test_canonical_parameters_describe_the_same_cuboid():
    from scipy.spatial.transform import Rotation

    from fine2coarse import geometry

    q = Rotation.random(6, random_state=0).as_quat()[:, [3, 0, 1, 2]]
    cub = CuboidSet(q, np.zeros((6, 3)), np.random.default_rng(0).uniform(0.1, 1, (6, 3)), np.ones(6), range(6))
    q2, h2 = cl.canonical_parameters(cub)
    same = CuboidSet(q2, cub.translation, h2, cub.existence, cub.index)
    c1 = geometry.corners(*cub.tensors()).sort(2).values
    c2 = geometry.corners(*same.tensors()).sort(2).values
    assert np.allclose(c1.numpy(), c2.numpy(), atol=1e-12)
    R2 = geometry.quaternion_to_matrix(torch.as_tensor(q2)).numpy()
    assert (np.trace(R2, axis1=1, axis2=2) >= 1 - 1e-9).all()  # closest to identity: angle <= 90 degrees
    # A box turned by 90 degrees about y with x/z extents swapped is the same box: one feature.
    turned = CuboidSet([[np.cos(np.pi / 4), 0, np.sin(np.pi / 4), 0]], [[0, 0, 0]], [[0.3, 0.1, 0.2]], [1], [0])
    plain = CuboidSet([[1, 0, 0, 0]], [[0, 0, 0]], [[0.2, 0.1, 0.3]], [1], [0])
    assert np.allclose(cl.shape_feature(turned, [0], canonical=True), cl.shape_feature(plain, [0], canonical=True))
    assert not np.allclose(cl.shape_feature(turned, [0]), cl.shape_feature(plain, [0]))
