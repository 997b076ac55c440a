"""Shape co-segmentation by cuboid index voting (the paper's section "Shape Co-Segmentation", after BSP-Net).

A cuboid abstraction is *consistent* when the same global index (the cuboid latent l_c^m the cuboid came
from) covers the same semantic part on every shape of a collection. Co-segmentation measures that:

1. Voting (`vote_index_labels`). Every labelled surface point of every annotated *training* shape votes
   for the part label of its nearest cuboid's key; each key takes the majority label. The key of a cuboid
   is its global `index` (unmerged predictions) or, after merging, its ancestor code `ancestors` (the bit
   mask of the predicted cuboids it was merged from).
2. Transfer (`IndexLabels.predict`). A test point gets the label of its nearest cuboid's key.
3. Scores (`part_scores`, `evaluate`): mean per-label accuracy (mAcc) and mean per-label IoU (mIoU).

"Nearest cuboid" (`nearest_cuboid`), DECISION: the smallest solid distance (0 inside the cuboid), ties
among the cuboids that contain the point broken by the smallest distance to the cuboid's surface, both
from `geometry.point_cuboid_distance`. A point on the seat that also lies inside the top of a leg cuboid
thus goes to the seat, whose face it lies on.

Unseen keys, DECISION: an ancestor code that no training shape produced takes the label with most votes
summed over its member indices (every training vote also counts for each bit of the voting cuboid's code),
and a key with no votes at all takes the category's most frequent label. `IndexLabels.fallbacks` counts
how often each rule fired.

Averaging (the PointNet convention), for one category with part labels l = 1..L:

    per shape:  IoU_l = |P_l & G_l| / |P_l | G_l|      (= 1 when P_l and G_l are both empty)
                Acc_l = |P_l & G_l| / |G_l|            (= 1 when both are empty, 0 when only G_l is empty)
                mIoU_shape = mean_l IoU_l,  mAcc_shape = mean_l Acc_l      over all L labels of the category
    category:   mIoU = mean over test shapes of mIoU_shape,  mAcc likewise

where P_l / G_l are the shape's points predicted as / annotated with label l (points with label -1 are
left out). `per_part[l]` is the mean over test shapes of IoU_l and Acc_l with the same conventions. A
label absent from a shape's annotation and prediction therefore scores 1 (PointNet); predicting a label
the shape does not have scores 0 for that label.

Labels are matched across shapes by *name* (`part_names`), so the procedural collections (names such as
'seat', 'leg') and ShapeNet-Part style `.pts`/`.seg` data (names '1', '2', ...) work the same way.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import Iterable, Sequence

import numpy as np
import torch

from fine2coarse import geometry
from fine2coarse.cuboids import CuboidSet

KEYS = ("index", "ancestors")


@dataclass
class LabelledShape:
    """One shape for co-segmentation: surface points (N, 3) with part labels (N,) (ids into `part_names`,
    -1 = unknown) and its kept cuboids, all in the same (normalised) frame."""

    points: np.ndarray
    labels: np.ndarray
    part_names: Sequence[str]
    cuboids: CuboidSet
    source: str = ""

    def __post_init__(self) -> None:
        self.points = np.asarray(self.points, dtype=np.float64)
        self.labels = np.asarray(self.labels, dtype=np.int64).reshape(-1)
        self.part_names = [str(n) for n in self.part_names]
        name = self.source or self.cuboids.source or "shape"
        if self.points.ndim != 2 or self.points.shape[1] != 3:
            raise ValueError(f"{name}: surface points must have shape (N, 3), got {self.points.shape}")
        if len(self.labels) != len(self.points):
            raise ValueError(f"{name}: {len(self.labels)} labels for {len(self.points)} surface points")
        bad = (self.labels < -1) | (self.labels >= len(self.part_names))
        if bad.any():
            raise ValueError(
                f"{name}: part label {int(self.labels[bad][0])} outside [-1, {len(self.part_names) - 1}] "
                f"(part_names has {len(self.part_names)} entries)"
            )
        if len(self.cuboids) == 0:
            raise ValueError(f"{name}: the cuboid set is empty (no kept cuboid to carry a label)")

    @property
    def name(self) -> str:
        return self.source or self.cuboids.source or "shape"

    def has_labels(self) -> bool:
        return bool((self.labels >= 0).any())

    def labels_in(self, vocabulary: Sequence[str]) -> np.ndarray:
        """The labels as ids into `vocabulary` (matched by part name); -1 stays -1."""
        lookup = {n: i for i, n in enumerate(vocabulary)}
        missing = [n for n in self.part_names if n not in lookup]
        if missing:
            raise ValueError(f"{self.name}: part name(s) {missing} are not in the category's parts {list(vocabulary)}")
        table = np.array([lookup[n] for n in self.part_names] + [-1], dtype=np.int64)  # table[-1] = -1
        return table[self.labels]


def nearest_cuboid(points: np.ndarray, cuboids: CuboidSet, chunk: int = 8192) -> np.ndarray:
    """Position (into `cuboids`) of each point's nearest cuboid. points (N, 3) -> (N,) int64.

    Smallest solid distance; among the cuboids containing the point, the smallest surface distance.
    """
    if len(cuboids) == 0:
        raise ValueError(f"nearest_cuboid: the cuboid set of {cuboids.source or 'this shape'!r} is empty")
    r, t, s = cuboids.tensors()
    pts = torch.as_tensor(np.asarray(points, dtype=np.float64))
    out = []
    for start in range(0, len(pts), chunk):
        p = pts[None, start : start + chunk]
        solid = geometry.point_cuboid_distance(p, r, t, s, solid=True)[0]  # (n, M)
        surface = geometry.point_cuboid_distance(p, r, t, s, solid=False)[0]
        tied = solid <= solid.min(1, keepdim=True).values + 1e-12
        out.append(torch.where(tied, surface, torch.full_like(surface, np.inf)).argmin(1))
    return torch.cat(out).numpy() if out else np.zeros(0, dtype=np.int64)


def cuboid_keys(cuboids: CuboidSet, key: str = "index") -> list[int]:
    """The voting key of every cuboid: its global index, or its ancestor code (a Python int bit mask)."""
    if key == "index":
        return [int(i) for i in cuboids.index]
    if key == "ancestors":
        return [int(a) for a in cuboids.ancestors]
    raise ValueError(f"cuboid key {key!r}: expected one of {list(KEYS)}")


def _bits(code: int) -> list[int]:
    out, m = [], 0
    while code:
        if code & 1:
            out.append(m)
        code >>= 1
        m += 1
    return out


@dataclass
class IndexLabels:
    """The result of voting: a part label for every cuboid key seen in training.

    votes: key -> (L,) vote counts; bit_votes: global index -> (L,) votes counted for each ancestor bit.
    """

    part_names: list
    key: str
    votes: dict = field(default_factory=dict)
    bit_votes: dict = field(default_factory=dict)
    fallbacks: Counter = field(default_factory=Counter)

    @property
    def label_of_key(self) -> dict:
        """key -> majority label id (ties: the smaller label id)."""
        return {k: int(np.argmax(v)) for k, v in self.votes.items()}

    def _total(self) -> np.ndarray:
        return np.sum(list(self.votes.values()), axis=0)

    def label(self, key_value: int) -> int:
        """The label for one cuboid key, with the fallbacks for unseen ancestor codes (module docstring)."""
        if key_value in self.votes:
            return int(np.argmax(self.votes[key_value]))
        bits = _bits(key_value) if self.key == "ancestors" else [key_value]
        hist = sum((self.bit_votes[b] for b in bits if b in self.bit_votes), np.zeros(len(self.part_names)))
        if hist.sum() > 0:
            self.fallbacks["member_indices"] += 1
            return int(np.argmax(hist))
        self.fallbacks["most_frequent_label"] += 1
        return int(np.argmax(self._total()))

    def predict(self, points: np.ndarray, cuboids: CuboidSet) -> np.ndarray:
        """Label transfer: each point takes the label of its nearest cuboid's key. (N, 3) -> (N,) label ids."""
        labels = np.array([self.label(k) for k in cuboid_keys(cuboids, self.key)], dtype=np.int64)
        return labels[nearest_cuboid(points, cuboids)]

    def to_dict(self) -> dict:
        """JSON-friendly: key (as a string; ancestor codes can exceed 64 bits) -> part name."""
        return {str(k): self.part_names[v] for k, v in sorted(self.label_of_key.items())}


def category_parts(shapes: Iterable[LabelledShape]) -> list[str]:
    """The category's part names: the union of the shapes' `part_names`, in order of first appearance."""
    names: list[str] = []
    for sh in shapes:
        names += [n for n in sh.part_names if n not in names]
    return names


def vote_index_labels(
    train: Sequence[LabelledShape], part_names: Sequence[str] | None = None, key: str = "index"
) -> IndexLabels:
    """Step 1: every labelled point of every training shape votes for its nearest cuboid's key.

    Shapes without any labelled point are left out; if none has labels this raises ValueError.
    """
    if key not in KEYS:
        raise ValueError(f"cuboid key {key!r}: expected one of {list(KEYS)}")
    train = list(train)
    labelled = [sh for sh in train if sh.has_labels()]
    if not labelled:
        names = ", ".join(sh.name for sh in train[:3]) + (" ..." if len(train) > 3 else "")
        raise ValueError(
            f"co-segmentation: none of the {len(train)} training shape(s) ({names or 'none given'}) has part "
            "labels (every surface label is -1); voting needs annotated training shapes"
        )
    part_names = list(part_names) if part_names is not None else category_parts(labelled)
    L = len(part_names)
    result = IndexLabels(part_names, key)
    for sh in labelled:
        gt = sh.labels_in(part_names)
        ok = gt >= 0
        owner = nearest_cuboid(sh.points[ok], sh.cuboids)
        keys = cuboid_keys(sh.cuboids, key)
        for m in range(len(sh.cuboids)):
            hist = np.bincount(gt[ok][owner == m], minlength=L).astype(np.float64)
            if hist.sum() == 0:
                continue
            result.votes[keys[m]] = result.votes.get(keys[m], np.zeros(L)) + hist
            for b in _bits(keys[m]) if key == "ancestors" else [keys[m]]:
                result.bit_votes[b] = result.bit_votes.get(b, np.zeros(L)) + hist
    return result


def part_scores(pred: np.ndarray, gt: np.ndarray, num_labels: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-label accuracy and IoU of one shape, PointNet convention (module docstring).

    pred, gt (N,) label ids; points with gt == -1 are ignored. -> acc (L,), iou (L,).
    """
    pred = np.asarray(pred).reshape(-1)
    gt = np.asarray(gt).reshape(-1)
    if pred.shape != gt.shape:
        raise ValueError(f"part_scores: {len(pred)} predicted labels for {len(gt)} ground-truth labels")
    keep = gt >= 0
    pred, gt = pred[keep], gt[keep]
    acc = np.ones(num_labels)
    iou = np.ones(num_labels)
    for lbl in range(num_labels):
        P, G = pred == lbl, gt == lbl
        inter, union, n_gt = np.sum(P & G), np.sum(P | G), np.sum(G)
        if union > 0:
            iou[lbl] = inter / union
        if n_gt > 0:
            acc[lbl] = inter / n_gt
        elif P.any():
            acc[lbl] = 0.0
    return acc, iou


def evaluate(mapping: IndexLabels, test: Sequence[LabelledShape]) -> dict:
    """Steps 2 and 3 on the test shapes: {"mAcc", "mIoU", "per_part": {name: {"acc", "iou"}}, "shapes",
    "skipped"} with fractions in [0, 1]. Test shapes without labels are skipped (named in "skipped")."""
    L = len(mapping.part_names)
    accs, ious, skipped = [], [], []
    for sh in test:
        if not sh.has_labels():
            skipped.append({"source": sh.name, "reason": "no part labels"})
            continue
        gt = sh.labels_in(mapping.part_names)
        pred = mapping.predict(sh.points, sh.cuboids)
        acc, iou = part_scores(pred, gt, L)
        accs.append(acc)
        ious.append(iou)
    if not accs:
        raise ValueError(f"co-segmentation: none of the {len(test)} test shape(s) has part labels to score against")
    accs, ious = np.array(accs), np.array(ious)  # (shapes, L)
    return {
        "mAcc": float(accs.mean(1).mean()),
        "mIoU": float(ious.mean(1).mean()),
        "per_part": {
            name: {"acc": float(accs[:, i].mean()), "iou": float(ious[:, i].mean())}
            for i, name in enumerate(mapping.part_names)
        },
        "shapes": len(accs),
        "skipped": skipped,
    }


def cosegment(
    train: Sequence[LabelledShape], test: Sequence[LabelledShape], key: str = "index",
    part_names: Sequence[str] | None = None,
) -> tuple[dict, IndexLabels]:
    """Vote on `train`, transfer to and score `test` (one category). -> (scores as `evaluate`, the mapping).

    The scores also hold "train_shapes", the key and its labels ("labels": key -> part name) and the
    fallback counts.
    """
    mapping = vote_index_labels(train, part_names or category_parts([*train, *test]), key)
    scores = evaluate(mapping, test)
    scores["train_shapes"] = sum(sh.has_labels() for sh in train)
    scores["key"] = key
    scores["labels"] = mapping.to_dict()
    scores["fallbacks"] = dict(mapping.fallbacks)
    return scores, mapping
