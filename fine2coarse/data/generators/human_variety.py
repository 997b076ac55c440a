"""human_variety.py
----------------
The humans of the variety corpus (`generate_variety_shape`): many body shapes and poses with the limbs
away from the body, with the same part labels (0 head, 1 torso, 2 arm, 3 leg).

Body shapes vary continuously: height 1.0-2.0 m with child proportions for the small ones (larger
head, shorter legs), girth (slim to heavy, with a belly), shoulder and hip widths, limb lengths and
thicknesses. Sub-types are pose types (each with random variation):
- ``running``    one thigh forward, one back, knees and elbows strongly bent, leaning forward
- ``reaching``   one arm forward and up, the other down or out, the body leaning into the reach
- ``kneeling``   on one knee: one shin on the floor behind, the other foot in front
- ``crouching``  hips and knees deeply bent, the back leaning forward, arms forward
- ``waving``     one arm raised sideways with the forearm up, legs apart
- ``lunge``      a long step: the front knee bent, the back leg stretched, arms out
- ``free``       every joint angle drawn from a wide range (the long tail of real poses)
- ``lying``      one of the poses above, the whole body turned to lie on its back, front or side (within
                 15 degrees of horizontal), its head pointing any way about the vertical
- ``tilted``     one of the poses above, the whole body tipped 20-160 degrees about a horizontal axis
                 (diving, cartwheels, high kicks, hand stands)

DECISION: the two whole-body sub-types are there because posed-body collections hold such frames
(a sequence of a person lying down, jumping or kicking) and a network that has only seen upright bodies
puts an upright skeleton on them: on the 39 TOSCA bodies of docs/real_meshes.md, the human networks pre-trained
before these sub-types existed scored lowest on exactly the bodies that lie, dive, kick high or leap. The shipped
human networks are pre-trained with them (scripts/make_checkpoints.py; their scores: docs/results.md).

Built in metres, y up, facing +z (the whole-body sub-types turned from that frame about the pelvis); the
skeleton is human.py's (`limb_direction`).
"""

from __future__ import annotations

import numpy as np

from fine2coarse.data.generators.human import _align_y, limb_direction
from fine2coarse.data.parts import Assembly, capsule, ellipsoid, rot_x, rot_y, rot_z, rotation_to

PART_NAMES = ("head", "torso", "arm", "leg")
POSES = ("running", "reaching", "kneeling", "crouching", "waving", "lunge", "free")  # pose types, body upright
TURNED = ("lying", "tilted")  # a pose type, then the whole body turned (`body_turn`)
SUBTYPES = POSES + TURNED
HEAD, TORSO, ARM, LEG = range(4)


def pose_angles(rng: np.random.Generator, subtype: str) -> dict:
    """Joint angles in degrees (pairs: right, left) for a pose type, with random variation.

    sh_abd / sh_flex: the upper arm swung out sideways / forwards; elbow: the forearm's extra
    flexion; hip_abd / hip_flex, knee: the same for the legs (knee bends the shin backwards);
    spine: the upper body's forward lean; twist: its turn about the vertical axis."""
    u = rng.uniform
    side = int(rng.integers(0, 2))  # which arm / leg leads

    def pair(lead, other):
        return (lead, other) if side == 0 else (other, lead)

    if subtype == "running":
        s = u(35, 60)
        p = dict(sh_abd=(u(5, 20), u(5, 20)), sh_flex=pair(-s * u(0.5, 0.9), s * u(0.6, 1.1)),
                 elbow=(u(70, 110), u(70, 110)), hip_abd=(u(2, 8), u(2, 8)),
                 hip_flex=pair(s * u(0.9, 1.3), -s * u(0.4, 0.8)), knee=pair(u(40, 90), u(60, 110)),
                 spine=u(5, 20))
    elif subtype == "reaching":
        p = dict(sh_abd=pair(u(0, 30), u(10, 60)), sh_flex=pair(u(70, 160), u(-20, 40)), elbow=pair(u(0, 30), u(0, 60)),
                 hip_abd=(u(3, 15), u(3, 15)), hip_flex=pair(u(-10, 20), u(-20, 10)), knee=(u(0, 25), u(0, 25)),
                 spine=u(5, 35))
    elif subtype == "kneeling":
        p = dict(sh_abd=(u(5, 40), u(5, 40)), sh_flex=(u(-20, 60), u(-20, 60)), elbow=(u(0, 80), u(0, 80)),
                 hip_abd=(u(3, 12), u(3, 12)), hip_flex=pair(u(70, 100), u(-20, 5)), knee=pair(u(75, 100), u(85, 110)),
                 spine=u(-5, 15))
    elif subtype == "crouching":
        p = dict(sh_abd=(u(5, 30), u(5, 30)), sh_flex=(u(30, 90), u(30, 90)), elbow=(u(0, 60), u(0, 60)),
                 hip_abd=(u(10, 30), u(10, 30)), hip_flex=(u(90, 125), u(90, 125)), knee=(u(100, 140), u(100, 140)),
                 spine=u(20, 45))
    elif subtype == "waving":
        p = dict(sh_abd=pair(u(100, 150), u(5, 30)), sh_flex=pair(u(-10, 20), u(-10, 20)),
                 elbow=pair(u(40, 100), u(0, 30)), hip_abd=(u(5, 18), u(5, 18)), hip_flex=(u(-5, 10), u(-5, 10)),
                 knee=(u(0, 15), u(0, 15)), spine=u(-5, 5))
    elif subtype == "lunge":
        p = dict(sh_abd=(u(30, 90), u(30, 90)), sh_flex=(u(-20, 40), u(-20, 40)), elbow=(u(0, 40), u(0, 40)),
                 hip_abd=(u(3, 12), u(3, 12)), hip_flex=pair(u(60, 90), u(-40, -20)), knee=pair(u(60, 95), u(0, 15)),
                 spine=u(-5, 15))
    elif subtype == "free":
        p = dict(sh_abd=(u(0, 160), u(0, 160)), sh_flex=(u(-40, 150), u(-40, 150)), elbow=(u(0, 120), u(0, 120)),
                 hip_abd=(u(0, 35), u(0, 35)), hip_flex=(u(-30, 100), u(-30, 100)), knee=(u(0, 120), u(0, 120)),
                 spine=u(-10, 40))
    else:
        raise ValueError(f"human: unknown variety pose {subtype!r}; expected one of {POSES}")
    p["twist"] = u(-25, 25)
    return p


def body_turn(rng: np.random.Generator, subtype: str) -> np.ndarray:
    """The whole-body rotation (3, 3) of a turned sub-type (TURNED), applied about the pelvis.

    lying: a quarter turn about x (on the back or the front) or about z (on a side), within 15 degrees,
    then any heading about the vertical y. tilted: 20-160 degrees about a horizontal axis of any heading."""
    u = rng.uniform
    if subtype == "lying":
        tip = np.radians(u(75, 105) * rng.choice([-1.0, 1.0]))
        R = rot_x(tip) if rng.random() < 0.5 else rot_z(tip)
        return rot_y(np.radians(u(-180, 180))) @ R
    if subtype == "tilted":
        heading = np.radians(u(-180, 180))
        return rot_y(heading) @ rot_x(np.radians(u(20, 160))) @ rot_y(-heading)
    raise ValueError(f"human: {subtype!r} is not a turned sub-type; expected one of {TURNED}")


def generate(rng: np.random.Generator, subtype: str):
    if subtype not in SUBTYPES:
        raise ValueError(f"human: unknown variety subtype {subtype!r}; expected one of {SUBTYPES}")
    a = Assembly(PART_NAMES)
    H = rng.uniform(1.0, 2.0)
    child = float(np.clip((1.5 - H) / 0.5, 0.0, 1.0))  # 0 adult .. 1 small child: bigger head, shorter legs
    build = rng.uniform(0.75, 1.5)
    belly = rng.uniform(0.0, 1.0) * max(build - 0.95, 0.0) / 0.55
    leg_len = H * rng.uniform(0.45, 0.5) * (1 - 0.12 * child)
    thigh, shin = leg_len * 0.52, leg_len * 0.48
    torso_len = H * rng.uniform(0.28, 0.32)
    upper_arm, fore_arm = H * rng.uniform(0.16, 0.2), H * rng.uniform(0.14, 0.17)
    shoulder_w = H * rng.uniform(0.2, 0.26) * build ** 0.4
    hip_w = H * rng.uniform(0.1, 0.14) * build ** 0.5
    r_head = H * rng.uniform(0.058, 0.068) * (1 + 0.45 * child)
    limb = rng.uniform(0.85, 1.15) * build ** 0.7
    r_thigh, r_shin = H * 0.045 * limb, H * 0.032 * limb
    r_arm, r_fore = H * 0.027 * limb, H * 0.021 * limb
    pose = POSES[int(rng.integers(0, len(POSES)))] if subtype in TURNED else subtype
    ang = {k: np.radians(v) for k, v in pose_angles(rng, pose).items()}
    params = dict(height=H, build=build, child=child, belly=belly, pose=pose)

    pelvis = np.array([0.0, leg_len, 0.0])
    Rs = rot_y(ang["twist"]) @ rot_x(-ang["spine"])  # lean forwards, then turn
    chest = pelvis + Rs @ np.array([0.0, torso_len * 0.75, 0.0])
    neck = pelvis + Rs @ np.array([0.0, torso_len, 0.0])

    from manifold3d import Manifold

    depth = H * 0.065 * build
    pieces = [
        ellipsoid(pelvis + Rs @ np.array([0, 0.02, 0]), (hip_w * 0.95, H * 0.06, depth * 1.05), R=Rs),
        ellipsoid(pelvis + Rs @ np.array([0, torso_len * 0.4, 0]), (hip_w * 0.85 * (1 + 0.3 * belly), H * 0.06,
                                                                   depth * (0.9 + 0.6 * belly)), R=Rs),
        ellipsoid(chest, (shoulder_w * 0.5, H * 0.07, depth * 1.1), R=Rs),
    ]
    if belly > 0.2:
        pieces.append(ellipsoid(pelvis + Rs @ np.array([0, torso_len * 0.35, depth * 0.5 * belly]),
                                (hip_w * 0.8, H * 0.07, depth * (0.7 + 0.5 * belly)), R=Rs))
    a.add(TORSO, Manifold.batch_hull(pieces))

    head_c = neck + Rs @ np.array([0.0, r_head * 1.35, r_head * 0.1])
    a.add(HEAD, capsule(neck - Rs @ np.array([0, 0.04 * H / 1.75, 0]), head_c, H * 0.028 * limb ** 0.5,
                        H * 0.03 * limb ** 0.5))
    a.add(HEAD, ellipsoid(head_c, (r_head * 0.85, r_head * 1.05, r_head * 0.95), R=Rs, segments=20))

    for k, side in enumerate((-1.0, 1.0)):
        sh = chest + Rs @ np.array([side * (shoulder_w / 2 - r_arm * 0.8), H * 0.04, 0.0])
        d1 = Rs @ limb_direction(side, ang["sh_abd"][k], ang["sh_flex"][k])
        elbow = sh + upper_arm * d1
        d2 = Rs @ limb_direction(side, ang["sh_abd"][k], ang["sh_flex"][k] + ang["elbow"][k])
        wrist = elbow + fore_arm * d2
        a.add(ARM, capsule(sh, elbow, r_arm * 1.05, r_arm * 0.9))
        a.add(ARM, capsule(elbow, wrist, r_fore * 0.95, r_fore * 0.75))
        a.add(ARM, ellipsoid(wrist + d2 * H * 0.045, (H * 0.022, H * 0.045, H * 0.03), segments=12, R=_align_y(d2)))

    for k, side in enumerate((-1.0, 1.0)):
        hip = pelvis + np.array([side * hip_w * 0.55, -0.02 * H / 1.75, 0.0])
        d1 = limb_direction(side, ang["hip_abd"][k], ang["hip_flex"][k])
        knee = hip + thigh * d1
        d2 = limb_direction(side, ang["hip_abd"][k] * 0.5, ang["hip_flex"][k] - ang["knee"][k])
        ankle = knee + shin * d2
        a.add(LEG, capsule(hip, knee, r_thigh, r_thigh * 0.75))
        a.add(LEG, capsule(knee, ankle, r_shin, r_shin * 0.6))
        # the foot points along +z, turned up towards the shin's direction when the shin lies back
        foot_dir = np.array([0.0, 0.0, 1.0]) if d2[1] < -0.5 else _unit(np.array([0.0, -d2[2], 0.0]) + [0, 0, 0.3])
        foot_c = ankle + foot_dir * H * 0.05 + np.array([0.0, -H * 0.015, 0.0])
        a.add(LEG, ellipsoid(foot_c, (H * 0.03, H * 0.022, H * 0.075), segments=12, R=rotation_to(foot_dir)))
    params.update({k: [float(np.degrees(x)) for x in np.atleast_1d(v)] for k, v in ang.items()})
    if subtype in TURNED:
        R = body_turn(rng, subtype)
        a.transform(R, pelvis - R @ pelvis)
        params["turn"] = R.tolist()
    return a, params


def _unit(v):
    return v / np.linalg.norm(v)
