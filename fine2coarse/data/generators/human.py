"""human.py
--------
Procedural humans: head, torso, arm, leg (the paper's fourth class is DFAUST humans, whose
co-segmentation parts are the same four).

A skeleton with varied proportions (height, shoulder and hip width, limb thickness, head size) is
posed by joint angles at the spine, shoulders, elbows, hips and knees, then dressed with capsules and
ellipsoids. Sub-types are pose types:
- ``standing``    arms down, small random joint angles
- ``t_pose``      arms out sideways
- ``arms_up``     arms raised above the shoulders, legs apart (a jumping jack)
- ``walking``     one leg forward, one back, arms swinging opposite
- ``sitting``     hips and knees bent by about 90 degrees

Built in metres, y up, facing +z.
"""

from __future__ import annotations

import numpy as np

from fine2coarse.data.parts import Assembly, capsule, ellipsoid, rot_x

PART_NAMES = ("head", "torso", "arm", "leg")
SUBTYPES = ("standing", "t_pose", "arms_up", "walking", "sitting")
HEAD, TORSO, ARM, LEG = range(4)


def limb_direction(side: float, abduction: float, flexion: float) -> np.ndarray:
    """Unit direction of a limb hanging down (0, -1, 0), swung out sideways by `abduction` (towards
    x = side) and forwards (towards +z) by `flexion` (radians)."""
    return np.array(
        [side * np.sin(abduction), -np.cos(abduction) * np.cos(flexion), np.cos(abduction) * np.sin(flexion)]
    )


def pose_angles(rng: np.random.Generator, subtype: str) -> dict:
    """Joint angles in degrees for a pose type, with random variation."""
    u = rng.uniform
    if subtype == "standing":
        p = dict(sh_abd=(u(5, 20), u(5, 20)), sh_flex=(u(-10, 15), u(-10, 15)), elbow=(u(0, 30), u(0, 30)),
                 hip_abd=(u(2, 8), u(2, 8)), hip_flex=(u(-5, 5), u(-5, 5)), knee=(u(0, 10), u(0, 10)), spine=u(-5, 8))
    elif subtype == "t_pose":
        p = dict(sh_abd=(u(80, 95), u(80, 95)), sh_flex=(u(-10, 10), u(-10, 10)), elbow=(u(0, 15), u(0, 15)),
                 hip_abd=(u(3, 12), u(3, 12)), hip_flex=(u(-5, 5), u(-5, 5)), knee=(u(0, 8), u(0, 8)), spine=u(-3, 5))
    elif subtype == "arms_up":
        p = dict(sh_abd=(u(140, 170), u(140, 170)), sh_flex=(u(-10, 10), u(-10, 10)), elbow=(u(0, 25), u(0, 25)),
                 hip_abd=(u(15, 28), u(15, 28)), hip_flex=(u(-5, 5), u(-5, 5)), knee=(u(0, 15), u(0, 15)),
                 spine=u(-5, 5))
    elif subtype == "walking":
        s = u(20, 35)
        p = dict(sh_abd=(u(5, 12), u(5, 12)), sh_flex=(-s * u(0.6, 1), s * u(0.6, 1)), elbow=(u(10, 40), u(10, 40)),
                 hip_abd=(u(2, 6), u(2, 6)), hip_flex=(s, -s * u(0.6, 1)), knee=(u(5, 20), u(20, 45)), spine=u(0, 10))
    elif subtype == "sitting":
        p = dict(sh_abd=(u(5, 15), u(5, 15)), sh_flex=(u(20, 50), u(20, 50)), elbow=(u(40, 80), u(40, 80)),
                 hip_abd=(u(5, 15), u(5, 15)), hip_flex=(u(80, 95), u(80, 95)), knee=(u(80, 100), u(80, 100)),
                 spine=u(-5, 10))
    else:
        raise ValueError(f"human: unknown subtype {subtype!r}; expected one of {SUBTYPES}")
    return p


def generate(rng: np.random.Generator, subtype: str):
    a = Assembly(PART_NAMES)
    H = rng.uniform(1.55, 1.95)
    build = rng.uniform(0.85, 1.2)  # girth factor
    leg_len = H * rng.uniform(0.45, 0.5)
    thigh, shin = leg_len * 0.52, leg_len * 0.48
    torso_len = H * rng.uniform(0.28, 0.32)
    upper_arm, fore_arm = H * rng.uniform(0.17, 0.2), H * rng.uniform(0.15, 0.17)
    shoulder_w = H * rng.uniform(0.21, 0.25) * build ** 0.5
    hip_w = H * rng.uniform(0.1, 0.13) * build ** 0.5
    r_head = H * rng.uniform(0.058, 0.068)
    r_thigh, r_shin = H * 0.045 * build, H * 0.032 * build
    r_arm, r_fore = H * 0.027 * build, H * 0.021 * build
    ang = {k: np.radians(v) for k, v in pose_angles(rng, subtype).items()}
    params = dict(height=H, build=build)

    pelvis = np.array([0.0, leg_len, 0.0])
    Rs = rot_x(-ang["spine"])  # bends the upper body forwards (towards +z)
    chest = pelvis + Rs @ np.array([0.0, torso_len * 0.75, 0.0])
    neck = pelvis + Rs @ np.array([0.0, torso_len, 0.0])

    # ---- torso: pelvis, waist and chest ellipsoids, hulled -------------------------------------
    from manifold3d import Manifold

    depth = H * 0.065 * build
    a.add(TORSO, Manifold.batch_hull([
        ellipsoid(pelvis + Rs @ np.array([0, 0.02, 0]), (hip_w * 0.95, H * 0.06, depth * 1.05), R=Rs),
        ellipsoid(pelvis + Rs @ np.array([0, torso_len * 0.4, 0]), (hip_w * 0.85, H * 0.06, depth * 0.9), R=Rs),
        ellipsoid(chest, (shoulder_w * 0.5, H * 0.07, depth * 1.1), R=Rs),
    ]))

    # ---- head and neck ---------------------------------------------------------------------------
    head_c = neck + Rs @ np.array([0.0, r_head * 1.35, r_head * 0.1])
    a.add(HEAD, capsule(neck - Rs @ np.array([0, 0.04, 0]), head_c, H * 0.028, H * 0.03))
    a.add(HEAD, ellipsoid(head_c, (r_head * 0.85, r_head * 1.05, r_head * 0.95), R=Rs, segments=20))

    # ---- arms: shoulder -> elbow -> wrist, hand ----------------------------------------------------
    for k, side in enumerate((-1.0, 1.0)):
        sh = chest + Rs @ np.array([side * (shoulder_w / 2 - r_arm * 0.8), H * 0.04, 0.0])
        d1 = Rs @ limb_direction(side, ang["sh_abd"][k], ang["sh_flex"][k])
        elbow = sh + upper_arm * d1
        d2 = Rs @ limb_direction(side, ang["sh_abd"][k], ang["sh_flex"][k] + ang["elbow"][k])
        wrist = elbow + fore_arm * d2
        a.add(ARM, capsule(sh, elbow, r_arm * 1.05, r_arm * 0.9))
        a.add(ARM, capsule(elbow, wrist, r_fore * 0.95, r_fore * 0.75))
        a.add(ARM, ellipsoid(wrist + d2 * H * 0.045, (H * 0.022, H * 0.045, H * 0.03), segments=12,
                             R=_align_y(d2)))

    # ---- legs: hip -> knee -> ankle, foot ------------------------------------------------------------
    for k, side in enumerate((-1.0, 1.0)):
        hip = pelvis + np.array([side * hip_w * 0.55, -0.02, 0.0])
        d1 = limb_direction(side, ang["hip_abd"][k], ang["hip_flex"][k])
        knee = hip + thigh * d1
        d2 = limb_direction(side, ang["hip_abd"][k] * 0.5, ang["hip_flex"][k] - ang["knee"][k])
        ankle = knee + shin * d2
        a.add(LEG, capsule(hip, knee, r_thigh, r_thigh * 0.75))
        a.add(LEG, capsule(knee, ankle, r_shin, r_shin * 0.6))
        foot_c = ankle + np.array([0.0, -H * 0.02, H * 0.05])
        a.add(LEG, ellipsoid(foot_c, (H * 0.03, H * 0.022, H * 0.075), segments=12))
    params.update({k: [float(np.degrees(x)) for x in np.atleast_1d(v)] for k, v in ang.items()})
    return a, params


def _align_y(d: np.ndarray) -> np.ndarray:
    """A rotation (3, 3) mapping -y onto the unit vector d: the hand's long axis along the forearm."""
    d = d / np.linalg.norm(d)
    y = np.array([0.0, -1.0, 0.0])
    v = np.cross(y, d)
    c = float(np.dot(y, d))
    if np.linalg.norm(v) < 1e-9:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    K = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + K + K @ K / (1 + c)  # Rodrigues: -y -> d

