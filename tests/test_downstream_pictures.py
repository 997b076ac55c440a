"""The downstream pictures build and render off screen (cluster grid, query rows, symmetry, segmentation)."""

import numpy as np
import pytest
from downstream_helpers import box_shape, four_legged_chair, pedestal_chair

from fine2coarse.downstream import pictures
from fine2coarse.downstream.symmetry import detect_symmetries

pv = pytest.importorskip("pyvista")


def _image(pl):
    img = np.asarray(pl.screenshot(None, return_img=True))
    pl.close()
    return img


def _sets(n=4):
    rng = np.random.default_rng(0)
    return [box_shape(four_legged_chair(rng) if k % 2 else pedestal_chair(rng), n=300, seed=k)[2] for k in range(n)]


def test_cluster_grid_and_retrieval_rows_render():
    sets = _sets()
    img = _image(pictures.cluster_grid(sets, [0, 1, 0, 1], per_cluster=2, cell=80, off_screen=True))
    assert img.shape[:2] == (160, 160) and img.std() > 1  # something was drawn
    img = _image(pictures.retrieval_rows(sets, [0, 1], np.array([[2, 1], [3, 0]]), cell=80, off_screen=True,
                                         labels=["a", "b", "c", "d"]))
    assert img.shape[:2] == (160, 240) and img.std() > 1


def test_symmetry_and_segmentation_views_colour_by_group_and_label():
    rng = np.random.default_rng(0)
    pts, labels, cub = box_shape(four_legged_chair(rng), n=4096, seed=0)
    res = detect_symmetries(pts, cub, 5e-4, 0.01)
    img = _image(pictures.symmetry_view(res, window_size=(200, 200), off_screen=True))
    legs = (pictures.palette(0) * 255).astype(int)  # the largest group (the legs) gets the first colour
    close = np.abs(img[..., :3].astype(int) - legs).sum(-1) < 60
    assert close.sum() > 20
    img = _image(pictures.segmentation_view(pts, labels, ["back", "seat", "leg", "arm"], window_size=(200, 200),
                                            off_screen=True))
    assert img.std() > 1


def test_empty_inputs_are_refused():
    with pytest.raises(ValueError, match="no shapes"):
        pictures.cluster_grid([], [])
