"""Box-built shapes with known parts for the downstream-task tests: every part is one cuboid, so a cuboid
set that "follows the parts" is known exactly, and surface points carry exact part labels."""

from __future__ import annotations

import numpy as np
import torch

from fine2coarse import geometry
from fine2coarse.cuboids import CuboidSet

CHAIR_PARTS = ["back", "seat", "leg", "arm"]


def yaw_quaternion(angle: float) -> list[float]:
    """Rotation by `angle` about the y (up) axis as (w, x, y, z)."""
    return [float(np.cos(angle / 2)), 0.0, float(np.sin(angle / 2)), 0.0]


def box_shape(parts, n: int = 3000, seed: int = 0, source: str = "", noise: float = 0.0):
    """parts: list of (part label, global index, centre, half size, quaternion or None).

    -> (points (n', 3), labels (n',), CuboidSet of the boxes). Points are sampled on every box's surface in
    proportion to its area; `noise` perturbs the returned cuboids (not the points) by that much.
    """
    g = torch.Generator().manual_seed(seed)
    rng = np.random.default_rng(seed)
    r = torch.tensor([p[4] or [1.0, 0, 0, 0] for p in parts], dtype=torch.float64)[None]
    t = torch.tensor([p[2] for p in parts], dtype=torch.float64)[None]
    s = torch.tensor([p[3] for p in parts], dtype=torch.float64)[None]
    area = geometry.surface_area(s)[0].numpy()
    counts = np.maximum(8, np.round(n * area / area.sum())).astype(int)
    pts, labels = [], []
    for m, c in enumerate(counts):
        p = geometry.sample_surface(r[:, m : m + 1], t[:, m : m + 1], s[:, m : m + 1], int(c), generator=g)
        pts.append(p[0, 0].numpy())
        labels.append(np.full(int(c), parts[m][0]))
    t_out = t[0].numpy() + noise * rng.standard_normal(t[0].shape)
    s_out = s[0].numpy() * (1 + noise * rng.standard_normal(s[0].shape))
    cuboids = CuboidSet(r[0].numpy(), t_out, np.abs(s_out), np.ones(len(parts)), [p[1] for p in parts], source=source)
    return np.concatenate(pts), np.concatenate(labels), cuboids


def four_legged_chair(rng: np.random.Generator, arms: bool = False):
    """Seat (index 0), back (1), four legs (2..5), optional arms (6, 7); labels into CHAIR_PARTS. Axis y is up."""
    w, d = rng.uniform(0.17, 0.23, 2)
    seat_h, leg_h = rng.uniform(0.02, 0.035), rng.uniform(0.15, 0.2)
    leg = rng.uniform(0.015, 0.025)
    back_h = rng.uniform(0.18, 0.25)
    parts = [
        (1, 0, [0, 0, 0], [w, seat_h, d], None),
        (0, 1, [0, seat_h + back_h, -d + 0.02], [w, back_h, 0.02], None),
    ]
    for k, (sx, sz) in enumerate([(-1, -1), (1, -1), (-1, 1), (1, 1)]):
        parts.append((2, 2 + k, [sx * (w - leg), -seat_h - leg_h, sz * (d - leg)], [leg, leg_h, leg], None))
    if arms:
        for k, sx in enumerate((-1, 1)):
            parts.append((3, 6 + k, [sx * (w - 0.015), seat_h + 0.08, 0.0], [0.015, 0.08, d * 0.8], None))
    return parts


def pedestal_chair(rng: np.random.Generator):
    """Seat (0), back (1), one central column (8) and a wide flat base (9)."""
    w, d = rng.uniform(0.17, 0.23, 2)
    seat_h, col_h = rng.uniform(0.02, 0.035), rng.uniform(0.15, 0.2)
    back_h = rng.uniform(0.18, 0.25)
    return [
        (1, 0, [0, 0, 0], [w, seat_h, d], None),
        (0, 1, [0, seat_h + back_h, -d + 0.02], [w, back_h, 0.02], None),
        (2, 8, [0, -seat_h - col_h, 0], [0.03, col_h, 0.03], None),
        (2, 9, [0, -seat_h - 2 * col_h, 0], [w, 0.015, d], None),
    ]


def swept_wing_plane(rng: np.random.Generator, sweep: float = 0.35):
    """Body (index 0), two swept wings (1, 2) mirrored in x, a tail fin (3) and two engines (4, 5).
    Labels into ["body", "wing", "tail", "engine"]."""
    half_span = rng.uniform(0.22, 0.28)
    return [
        (0, 0, [0, 0, 0], [0.04, 0.04, 0.4], None),
        (1, 1, [half_span * np.cos(sweep), 0, -half_span * np.sin(sweep) * 0.5], [half_span, 0.01, 0.07],
         yaw_quaternion(sweep)),
        (1, 2, [-half_span * np.cos(sweep), 0, -half_span * np.sin(sweep) * 0.5], [half_span, 0.01, 0.07],
         yaw_quaternion(-sweep)),
        (2, 3, [0, 0.12, -0.33], [0.008, 0.1, 0.07], None),
        (3, 4, [0.15, -0.05, 0.0], [0.025, 0.025, 0.06], None),
        (3, 5, [-0.15, -0.05, 0.0], [0.025, 0.025, 0.06], None),
    ]


def generated_part_boxes(category: str, index: int, num_points: int = 16384, seed: int = 0):
    """A procedural shape (fine2coarse.data.generators) with one oriented box per part piece, in the
    dataset frame. -> (points, labels, part names, piece names per cuboid, CuboidSet, subtype)."""
    from fine2coarse.data.generators import generate_shape
    from fine2coarse.downstream.part_boxes import mesh_part_cuboids

    sh = generate_shape(category, seed, index)
    pts, labels, pieces, cub = mesh_part_cuboids(sh.vertices, sh.faces, sh.face_labels, num_points, seed=index,
                                                 source=f"{category}_{index}")
    names = [sh.part_names[labels[pieces == p][0]] for p in cub.index]
    return pts, labels, list(sh.part_names), names, cub, sh.subtype



def label_rank_index(cuboids: CuboidSet, names, part_names, per_label: int = 8) -> np.ndarray:
    from fine2coarse.downstream.part_boxes import rank_index

    return rank_index(cuboids, names, part_names, per_label)
