"""CuboidSet's constructors and its frame: from_boxes, reindexed, the frame kept through subsets, merging and JSON;
the numpy front end (axes, nearest_cuboid) against float64 references; the one seeded subsample rule."""

import numpy as np
import pytest
import torch

from fine2coarse.cuboids import CuboidSet
from fine2coarse.data.normalize import up_rotation
from fine2coarse.data.sampling import subsample
from fine2coarse.merge import merge_cuboids


def test_from_boxes_defaults_and_torch_input():
    cs = CuboidSet.from_boxes(torch.zeros(2, 3, requires_grad=True), [[0.1, 0.2, 0.3]] * 2)
    assert cs.rotation.tolist() == [[1.0, 0.0, 0.0, 0.0]] * 2
    assert cs.existence.tolist() == [1.0, 1.0] and cs.index.tolist() == [0, 1] and cs.ancestors == [1, 2]
    assert not cs.has_up_rotation and cs.scale == 1.0
    with pytest.raises(ValueError, match="up_rotation of shape"):
        CuboidSet.from_boxes(np.zeros((1, 3)), np.ones((1, 3)), up_rotation=np.eye(2))


def test_reindexed_sets_indices_and_the_ancestors_that_go_with_them():
    cs = CuboidSet.from_boxes(np.zeros((3, 3)), np.ones((3, 3)), source="s", center=[1, 2, 3], scale=2.0)
    re = cs.reindexed([8, 3, 17])
    assert re.index.tolist() == [8, 3, 17] and re.ancestors == [1 << 8, 1 << 3, 1 << 17]
    assert re.source == "s" and re.scale == 2.0 and re.center.tolist() == [1, 2, 3]
    assert cs.index.tolist() == [0, 1, 2]  # the original is unchanged


def test_the_frame_travels_through_subsets_merging_and_json():
    R = up_rotation("z")
    cs = CuboidSet.from_boxes([[-0.06, 0, 0], [0.06, 0, 0], [0.4, 0.4, 0.4]], [[0.1, 0.05, 0.05]] * 3,
                              center=[5.0, 0, 0], scale=3.0, up_rotation=R)
    for other in (cs.subset([0, 2]), cs.existing(), merge_cuboids(cs, 1.0, 0.0),
                  CuboidSet.from_dict(cs.to_dict())):
        np.testing.assert_array_equal(other.up_rotation, R)
        assert other.scale == 3.0 and other.center.tolist() == [5.0, 0, 0]
    assert len(merge_cuboids(cs, 1.0, 0.0)) == 2  # the two overlapping boxes became one
    # original = R^T normalised * scale + center, for the centres (float64 reference)
    np.testing.assert_allclose(cs.in_original_frame().translation, cs.translation @ R * 3.0 + [5.0, 0, 0],
                               atol=1e-15)


def test_axes_and_nearest_cuboid_match_float64_references():
    rng = np.random.default_rng(0)
    q = rng.normal(size=(4, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    cs = CuboidSet.from_boxes(rng.uniform(-0.5, 0.5, (4, 3)), rng.uniform(0.05, 0.2, (4, 3)), q)
    w, x, y, z = q.T  # the rotation matrix of a unit quaternion, written out
    ref = np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], 1)
    np.testing.assert_allclose(cs.axes(), ref, atol=1e-12)
    # a point at a cuboid's centre is nearest to that cuboid when the boxes are apart
    apart = CuboidSet.from_boxes([[-1, 0, 0], [0, 0, 0], [1, 0, 0]], [[0.1, 0.1, 0.1]] * 3)
    assert apart.nearest_cuboid([[1.0, 0, 0], [-0.95, 0, 0], [0.2, 0, 0]]).tolist() == [2, 0, 1]
    with pytest.raises(ValueError, match="empty"):
        apart.subset([]).nearest_cuboid([[0.0, 0, 0]])


def test_subsample_rule():
    x = np.arange(30.0).reshape(10, 3)
    assert subsample(x, 10, np.random.default_rng(0)) is x and subsample(x, 12, np.random.default_rng(0)) is x
    got = subsample(x, 4, np.random.default_rng(1))
    np.testing.assert_array_equal(got, x[np.random.default_rng(1).choice(10, 4, replace=False)])
    perm = subsample(x, 10, np.random.default_rng(2), always_draw=True)
    assert perm is not x and sorted(perm[:, 0].tolist()) == x[:, 0].tolist()
