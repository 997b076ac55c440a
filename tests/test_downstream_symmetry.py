"""Partial symmetry detection: ICP with reflections, the squared Chamfer distance, groups."""

import numpy as np
import pytest
from downstream_helpers import box_shape, four_legged_chair, generated_part_boxes, swept_wing_plane
from scipy.spatial.transform import Rotation

from fine2coarse.cuboids import CuboidSet
from fine2coarse.downstream import symmetry as sym


def test_chamfer_squared_matches_brute_force():
    rng = np.random.default_rng(1)
    x, y = rng.normal(size=(40, 3)), rng.normal(size=(55, 3))
    d2 = ((x[:, None] - y[None]) ** 2).sum(-1)
    ref = d2.min(1).mean() + d2.min(0).mean()
    assert sym.chamfer_squared(x, y) == pytest.approx(ref, rel=1e-12)


@pytest.mark.parametrize("det", [1, -1])
def test_best_orthogonal_transform_recovers_rotations_and_reflections(det):
    rng = np.random.default_rng(2)
    x = rng.normal(size=(30, 3))
    A = Rotation.random(random_state=3).as_matrix() @ np.diag([1, 1, det])
    b = np.array([0.3, -0.2, 0.1])
    A_hat, b_hat = sym.best_orthogonal_transform(x, x @ A.T + b)
    assert np.allclose(A_hat, A, atol=1e-10) and np.allclose(b_hat, b, atol=1e-10)
    assert np.sign(np.linalg.det(A_hat)) == det


def test_icp_registers_a_mirror_image_that_no_rotation_reaches():
    """An asymmetric point set and its moved mirror image: ICP finds the transform, with det -1."""
    rng = np.random.default_rng(4)
    x = np.concatenate([rng.normal(size=(150, 3)) * [0.2, 0.05, 0.02],
                        rng.normal(size=(60, 3)) * 0.03 + [0.15, 0.08, 0]])
    y = x @ np.diag([-1.0, 1, 1]).T + [0.4, 0.0, 0.1]
    reg = sym.register(x, y)
    assert reg.chamfer < 1e-10 and reg.reflection
    assert np.allclose(reg.apply(x), y, atol=1e-6)
    assert np.allclose(reg.A, np.diag([-1.0, 1, 1]), atol=1e-6)  # the set is asymmetric: the map is unique


def test_four_legs_form_one_group_and_seat_and_back_are_alone():
    rng = np.random.default_rng(0)
    pts, _, cuboids = box_shape(four_legged_chair(rng), n=16384, seed=0, source="chair")
    res = sym.detect_symmetries(pts, cuboids, theta_sym=5e-4, eps_size=0.01)
    legs = [2, 3, 4, 5]
    assert sorted(res.groups[0]) == legs
    assert [0] in res.groups and [1] in res.groups
    assert res.chamfer[0, 2:].min() > 5e-4 * 4  # the seat is far from every leg
    d = res.to_dict()
    assert d["groups"][0] == legs and len(d["cuboids"]) == 6 and d["theta_sym"] == 5e-4
    assert sorted(sum(d["groups"], [])) == list(range(6))  # every cuboid in exactly one group


def test_swept_wings_mirror_each_other():
    rng = np.random.default_rng(1)
    pts, _, cuboids = box_shape(swept_wing_plane(rng), n=16384, seed=1, source="plane")
    res = sym.detect_symmetries(pts, cuboids, theta_sym=5e-4, eps_size=0.01)
    groups = [sorted(g) for g in res.groups]
    assert [1, 2] in groups  # wings
    assert [4, 5] in groups  # engines
    assert [0] in groups and [3] in groups  # body and fin have no partner
    reg = res.registrations[(1, 2)]
    # The wings are swept in opposite directions: the map between them is not a translation.
    assert not np.allclose(reg.A, np.eye(3), atol=0.1)


def test_threshold_decides():
    rng = np.random.default_rng(0)
    pts, _, cuboids = box_shape(four_legged_chair(rng), n=16384, seed=0)
    strict = sym.detect_symmetries(pts, cuboids, theta_sym=1e-7, eps_size=0.01, floor_correction=False)
    assert all(len(g) == 1 for g in strict.groups)  # sampling noise alone exceeds 1e-7
    loose = sym.detect_symmetries(pts, cuboids, theta_sym=1.0, eps_size=0.01)
    assert loose.groups == [list(range(6))]


def test_groups_are_connected_components():
    S = np.zeros((6, 6), dtype=bool)
    for i, j in [(0, 3), (3, 5), (1, 4)]:
        S[i, j] = S[j, i] = True
    assert sym.symmetry_groups(S) == [[0, 3, 5], [1, 4], [2]]


def test_part_points_use_the_enlarged_cuboid():
    cub = CuboidSet([[1, 0, 0, 0]], [[0, 0, 0]], [[0.1, 0.1, 0.1]], [1.0], [0])
    pts = np.array([[0.105, 0, 0], [0.115, 0, 0], [0, 0, 0]])
    assert len(sym.part_point_sets(pts, cub, eps_size=0.01)[0]) == 2
    assert len(sym.part_point_sets(pts, cub, eps_size=0.0)[0]) == 1


def test_bad_inputs_give_clear_errors():
    empty = CuboidSet(np.zeros((0, 4)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0), source="s.obj")
    with pytest.raises(ValueError, match="s.obj.*empty"):
        sym.detect_symmetries(np.zeros((10, 3)), empty, 5e-4, 0.01)
    cub = CuboidSet([[1, 0, 0, 0]], [[0, 0, 0]], [[0.1, 0.1, 0.1]], [1.0], [0])
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        sym.part_point_sets(np.zeros((10, 2)), cub, 0.01)
    with pytest.raises(ValueError, match="theta_sym"):
        sym.detect_symmetries(np.zeros((10, 3)), cub, 0.0, 0.01)


def test_small_parts_are_not_registered():
    rng = np.random.default_rng(0)
    pts, _, cuboids = box_shape(four_legged_chair(rng), n=16384, seed=0)
    far = CuboidSet([[1, 0, 0, 0]], [[5, 5, 5]], [[0.1, 0.1, 0.1]], [1.0], [99])
    both = CuboidSet(
        np.r_[cuboids.rotation, far.rotation], np.r_[cuboids.translation, far.translation],
        np.r_[cuboids.half_size, far.half_size], np.ones(7), np.r_[cuboids.index, 99],
    )
    res = sym.detect_symmetries(pts, both, 5e-4, 0.01)
    assert np.isinf(res.chamfer[6, :6]).all() and [6] in res.groups


# --- procedural shapes, one box fitted to every part piece (no network involved) ---------------------
def _groups_by_name(res, names):
    return sorted(sorted(names[m] for m in g) for g in res.groups)


def _find(category, want, tries=40):
    """The first procedural shape (by index) whose generator parameters satisfy `want`."""
    from fine2coarse.data.generators import generate_shape

    for i in range(tries):
        sh = generate_shape(category, 0, i)
        if want(sh):
            return i
    raise AssertionError(f"no {category} among the first {tries} satisfies the test's condition")


def test_generated_chair_legs_form_one_group_and_the_seat_is_alone():
    # Four separate legs (no stretchers joining them) and a back that is not a slab like the seat.
    i = _find("chair", lambda sh: sh.subtype == "four_legs" and not sh.params.get("stretchers")
              and sh.params["back_style"] != "solid")
    pts, _, _, names, cub, subtype = generated_part_boxes("chair", i)
    assert names.count("leg") == 4
    res = sym.detect_symmetries(pts, cub, theta_sym=5e-4, eps_size=0.01)
    legs = sorted(m for m, n in enumerate(names) if n == "leg")
    assert legs in res.groups
    seat = names.index("seat")
    assert [seat] in res.groups and np.sort(res.excess[seat])[1] > 5e-4
    if names.count("arm") == 2:
        assert sorted(m for m, n in enumerate(names) if n == "arm") in res.groups


def test_floor_correction_finds_congruent_parts_in_sparse_samples():
    """Two legs sampled sparsely: the raw Delta exceeds theta_sym because of the sampling alone; the excess
    over the estimated floor does not, and a clearly different part stays far."""
    rng = np.random.default_rng(0)
    pts, _, cuboids = box_shape(four_legged_chair(rng), n=2048, seed=0)
    raw = sym.detect_symmetries(pts, cuboids, 5e-4, 0.01, floor_correction=False)
    corrected = sym.detect_symmetries(pts, cuboids, 5e-4, 0.01)
    assert raw.chamfer[2, 3] > 5e-4 and corrected.excess[2, 3] < 5e-4
    assert [2, 3, 4, 5] in corrected.groups and [0] in corrected.groups
    assert (corrected.floors > 0).all() and (corrected.excess <= corrected.chamfer).all()


def test_sampling_floor_matches_the_planar_poisson_value():
    # A flat square of area A with n uniform points: S ~ 4 / (pi rho) = 4 A / (pi n).
    rng = np.random.default_rng(0)
    n = 4000
    x = np.c_[rng.uniform(0, 1, (n, 2)), np.zeros(n)]
    assert sym.sampling_floor(x, rng, splits=5) == pytest.approx(4 / (np.pi * n), rel=0.1)


def test_generated_airliner_wings_mirror_each_other():
    i = _find("airplane", lambda sh: sh.subtype == "airliner")
    pts, _, _, names, cub, subtype = generated_part_boxes("airplane", i)
    res = sym.detect_symmetries(pts, cub, theta_sym=5e-4, eps_size=0.01)
    wings = sorted(m for m, n in enumerate(names) if n == "wing")
    assert len(wings) == 2 and wings in [sorted(g) for g in res.groups]
    assert [names.index("body")] in res.groups
    assert cub.translation[wings[0], 0] * cub.translation[wings[1], 0] < 0  # one on each side
