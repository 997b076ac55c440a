"""Co-segmentation: index voting, label transfer, mAcc/mIoU with the PointNet convention."""

from pathlib import Path

import numpy as np
import pytest
from downstream_helpers import CHAIR_PARTS, box_shape, four_legged_chair, generated_part_boxes, label_rank_index

from fine2coarse.cuboids import CuboidSet
from fine2coarse.downstream import cosegmentation as cs


def _collection(n, seed, noise=0.0, shuffle=False, arms_every=3):
    rng = np.random.default_rng(seed)
    shapes = []
    for k in range(n):
        parts = four_legged_chair(rng, arms=(k % arms_every == 0))
        pts, labels, cub = box_shape(parts, n=2000, seed=seed * 100 + k, source=f"chair_{seed}_{k}", noise=noise)
        if shuffle:  # an inconsistent abstraction: the same latent covers different parts on different shapes
            cub.index = rng.permutation(cub.index)
            cub.ancestors = [1 << int(i) for i in cub.index]
        shapes.append(cs.LabelledShape(pts, labels, CHAIR_PARTS, cub, cub.source))
    return shapes


def test_part_scores_hand_values_and_pointnet_convention():
    gt = np.array([0, 0, 0, 1, 1, -1])
    pred = np.array([0, 0, 1, 1, 2, 0])
    acc, iou = cs.part_scores(pred, gt, 4)
    # label 2 predicted but absent -> 0; label 3 absent from both -> 1
    assert np.allclose(acc, [2 / 3, 1 / 2, 0.0, 1.0])
    assert np.allclose(iou, [2 / 3, 1 / 3, 0.0, 1.0])


def test_part_scores_against_brute_force():
    rng = np.random.default_rng(0)
    gt, pred = rng.integers(-1, 4, 500), rng.integers(0, 4, 500)
    acc, iou = cs.part_scores(pred, gt, 5)
    ok = gt >= 0
    for lbl in range(5):
        P = [p == lbl for p, g in zip(pred[ok], gt[ok])]
        G = [g == lbl for g in gt[ok]]
        inter = sum(p and g for p, g in zip(P, G))
        union = sum(p or g for p, g in zip(P, G))
        assert iou[lbl] == pytest.approx(inter / union if union else 1.0)
        assert acc[lbl] == pytest.approx(inter / sum(G) if sum(G) else (0.0 if any(P) else 1.0))


def test_nearest_cuboid_prefers_the_face_a_point_lies_on():
    # A seat slab and a leg whose top pokes into it: a point on the seat's bottom face inside the leg.
    cub = CuboidSet([[1, 0, 0, 0]] * 2, [[0, 0, 0], [0, -0.2, 0]], [[0.3, 0.03, 0.3], [0.02, 0.2, 0.02]], [1, 1],
                    [0, 1])
    pts = np.array([[0.0, -0.03, 0.0], [0.0, -0.1, 0.019], [0.5, 0, 0]])
    assert cs.nearest_cuboid(pts, cub).tolist() == [0, 1, 0]


def test_consistent_cuboids_give_high_miou_and_shuffled_ones_do_not():
    train, test = _collection(12, 0, noise=0.005), _collection(6, 1, noise=0.005)
    scores, mapping = cs.cosegment(train, test)
    assert mapping.label_of_key == {0: 1, 1: 0, 2: 2, 3: 2, 4: 2, 5: 2, 6: 3, 7: 3}
    assert scores["mIoU"] > 0.9 and scores["mAcc"] > 0.9
    assert set(scores["per_part"]) == set(CHAIR_PARTS) and scores["shapes"] == 6
    shuffled, _ = cs.cosegment(_collection(12, 0, shuffle=True), _collection(6, 1, shuffle=True))
    assert shuffled["mIoU"] < 0.6
    assert shuffled["mIoU"] < scores["mIoU"] - 0.3


def test_ancestor_codes_after_merging_and_unseen_codes():
    train, test = _collection(6, 0), _collection(3, 1)

    def merge_legs(sh):  # legs 2..5 merged into one cuboid with the OR-ed ancestor code
        c = sh.cuboids
        lo, hi = (c.translation - c.half_size)[2:6].min(0), (c.translation + c.half_size)[2:6].max(0)
        keep = [i for i in range(len(c)) if c.index[i] not in (2, 3, 4, 5)]
        merged = CuboidSet(
            np.r_[c.rotation[keep], [[1, 0, 0, 0]]], np.r_[c.translation[keep], [(lo + hi) / 2]],
            np.r_[c.half_size[keep], [(hi - lo) / 2]], np.ones(len(keep) + 1), np.r_[c.index[keep], 2],
            [c.ancestors[i] for i in keep] + [0b111100], source=c.source,
        )
        return cs.LabelledShape(sh.points, sh.labels, sh.part_names, merged, sh.source)

    scores, mapping = cs.cosegment([merge_legs(s) for s in train], [merge_legs(s) for s in test], key="ancestors")
    assert mapping.label(0b111100) == CHAIR_PARTS.index("leg")
    assert scores["mIoU"] > 0.7 and scores["key"] == "ancestors"
    # An ancestor code no training shape produced: decided by the votes of its member indices.
    assert mapping.label(0b001100) == CHAIR_PARTS.index("leg") and mapping.fallbacks["member_indices"] == 1


def test_labels_are_matched_by_name_across_shapes():
    a = _collection(4, 0)
    # The same shapes with part names in another order (as another file might list them).
    order = [2, 0, 3, 1]
    b = [
        cs.LabelledShape(s.points, np.array([order.index(lbl) for lbl in s.labels]), [CHAIR_PARTS[o] for o in order],
                         s.cuboids, s.source)
        for s in a
    ]
    sa, _ = cs.cosegment(a[:3], a[3:])
    sb, _ = cs.cosegment(b[:3], b[3:], part_names=CHAIR_PARTS)
    assert sa["mIoU"] == pytest.approx(sb["mIoU"]) and sa["per_part"] == sb["per_part"]


def test_bad_inputs_give_clear_errors():
    train = _collection(2, 0)
    unlabelled = [cs.LabelledShape(s.points, np.full(len(s.points), -1), s.part_names, s.cuboids, s.source)
                  for s in train]
    with pytest.raises(ValueError, match="none of the 2 training shape.*chair_0_0.*part labels"):
        cs.vote_index_labels(unlabelled)
    empty = CuboidSet(np.zeros((0, 4)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0))
    with pytest.raises(ValueError, match="bad.obj: the cuboid set is empty"):
        cs.LabelledShape(train[0].points, train[0].labels, CHAIR_PARTS, empty, "bad.obj")
    with pytest.raises(ValueError, match="part label 7 outside"):
        cs.LabelledShape(train[0].points, np.full(len(train[0].points), 7), CHAIR_PARTS, train[0].cuboids, "x")
    with pytest.raises(ValueError, match="3 labels for"):
        cs.LabelledShape(train[0].points, [0, 1, 2], CHAIR_PARTS, train[0].cuboids, "x")
    with pytest.raises(ValueError, match="cuboid key 'bits'"):
        cs.vote_index_labels(train, key="bits")
    mapping = cs.vote_index_labels(train)
    with pytest.raises(ValueError, match="none of the 2 test shape"):
        cs.evaluate(mapping, unlabelled)
    with pytest.raises(ValueError, match=r"part name\(s\) \['wheel'\]"):
        cs.LabelledShape(train[0].points, train[0].labels, ["wheel", "seat", "leg", "arm"], train[0].cuboids,
                         "x").labels_in(CHAIR_PARTS)


# --- procedural chairs, one box fitted to every part piece (no network involved) ---------------------
def _generated(indices, shuffle_seed=None):
    rng = np.random.default_rng(shuffle_seed)
    shapes = []
    for i in indices:
        pts, labels, part_names, names, cub, _ = generated_part_boxes("chair", i, num_points=3000)
        cub.index = label_rank_index(cub, names, part_names)
        if shuffle_seed is not None:
            cub.index = rng.permutation(cub.index)
        cub.ancestors = [1 << int(i) for i in cub.index]
        shapes.append(cs.LabelledShape(pts, labels, part_names, cub, cub.source))
    return shapes


def test_generated_chairs_with_part_boxes_cosegment_well_and_shuffled_do_not():
    scores, _ = cs.cosegment(_generated(range(0, 9)), _generated(range(9, 13)))
    assert scores["mIoU"] > 0.85 and scores["mAcc"] > 0.85
    shuffled, _ = cs.cosegment(_generated(range(0, 9), 1), _generated(range(9, 13), 2))
    assert shuffled["mIoU"] < scores["mIoU"] - 0.3


def test_shapenet_part_style_pts_seg_labels(tmp_path):
    """Labelled point clouds in the ShapeNet-Part layout (.pts + 1-based .seg, no part names) go through
    `prepare` and co-segment by name ('part_1', ...) like the procedural labels."""
    from fine2coarse.cli import main
    from fine2coarse.data.dataset import PreparedDataset

    rng = np.random.default_rng(3)
    raw = tmp_path / "raw"
    raw.mkdir()
    boxes = {}
    for k in range(10):
        pts, labels, cub = box_shape(four_legged_chair(rng, arms=k % 2 == 0), n=4096, seed=k)
        np.savetxt(raw / f"chair_{k}.pts", pts, fmt="%.6f")
        np.savetxt(raw / f"chair_{k}.seg", labels + 1, fmt="%d")
        boxes[f"chair_{k}"] = cub
    assert main(["prepare", str(raw), "--out", str(tmp_path / "data"), "--category", "chair", "--quiet"]) == 0
    ds = PreparedDataset(tmp_path / "data")
    split = {"train": [], "test": []}
    for rec in ds.records():
        a = ds.load(rec)
        cub = boxes[Path(rec["file"]).stem]
        # The cuboids of the raw shape, in the dataset's normalised frame: (original - center) / scale.
        cub = CuboidSet(cub.rotation, (cub.translation - a["center"]) / a["scale"], cub.half_size / a["scale"],
                        cub.existence, cub.index)
        split[rec["split"]].append(cs.LabelledShape(a["surface_points"], a["surface_labels"], a["part_names"], cub,
                                                    rec["source"]))
    assert split["train"] and split["test"]
    scores, mapping = cs.cosegment(split["train"], split["test"])
    assert set(mapping.part_names) == {"part_1", "part_2", "part_3", "part_4"}
    assert mapping.label_of_key[0] == mapping.part_names.index("part_2")  # the seat (label 1) is .seg label 2
    assert scores["mIoU"] > 0.9
