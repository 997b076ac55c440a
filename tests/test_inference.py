"""summarize_prediction: empty, thin and degenerate cuboids and part purity on hand-made predictions."""

import pytest
import torch

from fine2coarse.diagnostics import EMPTY_SHARE, summarize_prediction
from fine2coarse.geometry import sample_surface

IDENTITY = [1.0, 0.0, 0.0, 0.0]
# Ground truth: a thick slab (part 0) at y = 0 and a thin plate (part 1) beside it.
SLAB = ([-0.25, 0.0, 0.0], [0.2, 0.05, 0.2])
PLATE = ([0.25, 0.0, 0.0], [0.2, 0.008, 0.2])


def _pred(boxes, gammas):
    M = len(boxes)
    return {
        "rotation": torch.tensor([IDENTITY] * M)[None],
        "translation": torch.tensor([b[0] for b in boxes])[None],
        "half_size": torch.tensor([b[1] for b in boxes])[None],
        "existence": torch.tensor(gammas)[None],
        "index": torch.arange(M) + 10,
    }


def _shape(n_per_part=1024):
    g = _pred([SLAB, PLATE], [1.0, 1.0])
    pts = sample_surface(g["rotation"], g["translation"], g["half_size"], n_per_part,
                         generator=torch.Generator().manual_seed(0))  # (1, 2, J, 3)
    labels = torch.arange(2).repeat_interleave(n_per_part)[None]
    return pts.reshape(1, -1, 3), labels


def test_exact_fit_with_a_surplus_cuboid_and_a_dead_one():
    pts, labels = _shape()
    tiny = ([-0.25, 0.0, 0.0], [0.005, 0.005, 0.005])  # inside the slab: no point is nearest to it
    far = ([0.0, 0.9, 0.0], [0.1, 0.1, 0.1])  # gamma 0.1: does not exist
    s = summarize_prediction(_pred([SLAB, PLATE, tiny, far], [0.9, 0.8, 0.7, 0.1]), pts, labels)
    assert s["counts"] == [3] and s["mean_cuboids"] == 3.0
    assert s["empty"] == 1 and s["mean_covering"] == 2.0
    assert s["thin"] == 1  # the plate: half-size 0.008 <= 2 x 0.005, but as thick as its points
    assert s["degenerate"] == 0
    assert s["min_half_size"] == pytest.approx(0.005)
    assert s["purity"] == 1.0
    assert s["parts"] == {10: [1024, 0], 11: [0, 1024]}


def test_a_flat_plate_on_a_thick_part_is_degenerate():
    pts, labels = _shape()
    flat = ([-0.25, 0.05, 0.0], [0.2, 0.006, 0.2])  # lies on the slab's top face
    s = summarize_prediction(_pred([flat, PLATE], [1.0, 1.0]), pts, labels)
    assert s["empty"] == 0 and s["thin"] == 2 and s["degenerate"] == 1
    # a larger floor changes what is thin, not what covers points
    s2 = summarize_prediction(_pred([flat, PLATE], [1.0, 1.0]), pts, labels, min_half_size=0.001)
    assert s2["thin"] == 0 and s2["degenerate"] == 0 and s2["empty"] == 0


def test_empty_share_threshold_and_no_existing_cuboid():
    pts, labels = _shape()
    # a cuboid that takes just under EMPTY_SHARE of the points: the plate's far edge strip
    n = pts.shape[1]
    strip_w = 0.4 * (EMPTY_SHARE * 0.5)  # the strip's share of the plate's top and bottom faces
    edge = ([0.45 - strip_w / 2, 0.0, 0.0], [strip_w / 2, 0.009, 0.2])
    s = summarize_prediction(_pred([SLAB, PLATE, edge], [1.0, 1.0, 1.0]), pts, labels)
    got = s["parts"].get(12, [0, 0])
    assert sum(got) < EMPTY_SHARE * n and s["empty"] == 1
    s0 = summarize_prediction(_pred([SLAB], [0.2]), pts, labels)
    assert s0["counts"] == [0] and s0["mean_covering"] == 0.0 and s0["empty"] == 0 and "purity" not in s0
