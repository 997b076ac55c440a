"""chair.py
--------
Procedural chairs: back, seat, leg, arm (the parts of the ShapeNet-Part chair benchmark).

Sub-types (the `subtype` of each shape, used to check cluster purity):
- ``four_legs``  four straight or splayed legs, square or round, with or without stretchers
- ``pedestal``   a central column on a star base with 4 or 5 spokes and feet
- ``sled``       two tube frames (front post, floor runner, back post) on each side
Within every sub-type: a solid, framed or slatted back (tilted back by 0-15 degrees) and arms or none.

Built in metres, y up, front at +z; normalised later.
"""

from __future__ import annotations

import numpy as np

from fine2coarse.data.parts import Assembly, beam, box, capsule, cylinder, rot_x, rot_y, transform

PART_NAMES = ("back", "seat", "leg", "arm")
SUBTYPES = ("four_legs", "pedestal", "sled")
BACK, SEAT, LEG, ARM = range(4)
OV = 0.012  # overlap of attached parts (metres): the union rule of parts.py


def generate(rng: np.random.Generator, subtype: str):
    if subtype not in SUBTYPES:
        raise ValueError(f"chair: unknown subtype {subtype!r}; expected one of {SUBTYPES}")
    # DECISION: styles correlate with the sub-type as in real collections (office chairs on pedestals
    # have high solid backs and often arms, sled chairs thin seats and low backs), so that sub-types
    # are discoverable by clustering; every combination still occurs.
    style = {
        "four_legs": dict(t=(0.03, 0.07), bh=(0.30, 0.50), backs=(1, 1, 1), arms=0.3),
        "pedestal": dict(t=(0.06, 0.10), bh=(0.45, 0.65), backs=(6, 2, 1), arms=0.6),
        "sled": dict(t=(0.02, 0.04), bh=(0.28, 0.45), backs=(1, 2, 3), arms=0.2),
    }[subtype]
    a = Assembly(PART_NAMES)
    w = rng.uniform(0.40, 0.60)  # seat width (x)
    d = rng.uniform(0.38, 0.55)  # seat depth (z)
    t = rng.uniform(*style["t"])  # seat thickness
    h = rng.uniform(0.38, 0.50)  # height of the seat's underside
    a.add(SEAT, box((0, h + t / 2, 0), (w, t, d)))
    params = dict(seat_width=w, seat_depth=d, seat_height=h)

    # ---- back ------------------------------------------------------------------------------------
    p = np.asarray(style["backs"], float)
    back_style = rng.choice(["solid", "framed", "slatted"], p=p / p.sum())
    bh = rng.uniform(*style["bh"])
    bt = rng.uniform(0.025, 0.06)
    bw = w * rng.uniform(0.80, 0.97)
    tilt = np.radians(rng.uniform(0, 15))
    pivot = np.array([0.0, h + t, -d / 2 + bt / 2 + rng.uniform(0.004, 0.02)])
    R = rot_x(-tilt)  # leans the top towards -z

    def back_part(center, size):  # a box in the back's frame (origin at the pivot), tilted
        return transform(box(center, size), R, pivot)

    base = -OV - t * 0.5  # the back reaches into the seat
    if back_style == "solid":
        a.add(BACK, back_part((0, base + (bh + OV + t * 0.5) / 2, 0), (bw, bh + OV + t * 0.5, bt)))
    else:
        pw = rng.uniform(0.03, 0.05)  # post width
        rail = rng.uniform(0.05, 0.12)
        for sx in (-1, 1):
            a.add(BACK, back_part((sx * (bw / 2 - pw / 2), base + (bh - base) / 2, 0), (pw, bh - base, bt)))
        a.add(BACK, back_part((0, bh - rail / 2, 0), (bw - pw, rail, bt * 0.8)))
        if back_style == "framed":
            a.add(BACK, back_part((0, bh * 0.45, 0), (bw - pw, bh * 0.5, bt * 0.4)))  # inset panel
        else:
            n = int(rng.integers(3, 7))
            sw = (bw - 2 * pw) / (2 * n + 1) * rng.uniform(0.7, 1.2)
            for k in range(n):
                x = -bw / 2 + pw + (bw - 2 * pw) * (k + 1) / (n + 1)
                a.add(BACK, back_part((x, (bh - rail / 2 - t * 0.3) / 2, 0), (sw, bh - rail / 2 + t * 0.3, bt * 0.6)))
    params.update(back_style=str(back_style), back_height=bh)

    # ---- legs ------------------------------------------------------------------------------------
    if subtype == "four_legs":
        lt = rng.uniform(0.025, 0.05)
        round_legs = rng.random() < 0.35
        splay = rng.uniform(0.0, 0.06) if rng.random() < 0.5 else 0.0
        inset = rng.uniform(0.006, 0.04)
        top_y = h + OV
        feet, tops = [], []
        for sx in (-1, 1):
            for sz in (-1, 1):
                xt, zt = sx * (w / 2 - lt / 2 - inset), sz * (d / 2 - lt / 2 - inset)
                xb, zb = xt + sx * splay, zt + sz * splay
                tops.append((xt, zt))
                feet.append((xb, zb))
                if round_legs:
                    a.add(LEG, cylinder((xb, 0, zb), (xt, top_y, zt), lt / 2, lt * 0.45))
                else:
                    a.add(LEG, beam((xb, 0.0005, zb), (xt, top_y - 0.0005, zt), lt))
        if rng.random() < 0.5:  # stretchers: sides (along z) and front/back (along x) at other heights
            ys = rng.uniform(0.08, 0.25) * h / 0.45
            st = lt * 0.55

            def at(k, y):  # leg centre k at height y (legs interpolate between foot and top)
                (xb, zb), (xt, zt) = feet[k], tops[k]
                f = y / top_y
                return xb + (xt - xb) * f, zb + (zt - zb) * f

            y2 = ys + rng.uniform(0.03, 0.08)
            for k0, k1, y in ((0, 1, ys), (2, 3, ys), (0, 2, y2), (1, 3, y2)):
                (x0, z0), (x1, z1) = at(k0, y), at(k1, y)
                a.add(LEG, cylinder((x0, y, z0), (x1, y, z1), st / 2))
            params["stretchers"] = True
        params.update(leg_splay=splay, round_legs=bool(round_legs))
    elif subtype == "pedestal":
        r = rng.uniform(0.025, 0.045)
        n = int(rng.choice([4, 5], p=[0.3, 0.7]))
        L = rng.uniform(0.24, 0.34)
        sw, sh = rng.uniform(0.035, 0.06), rng.uniform(0.03, 0.05)
        foot_h = rng.uniform(0.03, 0.06)
        hub_r = max(sw * 1.3, r * 1.5)
        a.add(LEG, cylinder((0, foot_h + sh * 0.5, 0), (0, h + OV, 0), r))
        a.add(LEG, cylinder((0, foot_h - 0.01, 0), (0, foot_h + sh + 0.015, 0), hub_r))
        phase = rng.uniform(0, 2 * np.pi)
        for k in range(n):
            ang = phase + 2 * np.pi * k / n
            spoke = box((L / 2 + hub_r * 0.2, foot_h + sh / 2, 0), (L - hub_r * 0.4, sh, sw))
            a.add(LEG, transform(spoke, rot_y(ang), (0, 0, 0)))
            tip = rot_y(ang) @ np.array([L - sw * 0.4, 0, 0])
            a.add(LEG, cylinder((tip[0], 0, tip[2]), (tip[0], foot_h + sh * 0.5, tip[2]), sw * 0.45))
        params.update(spokes=n, base_radius=L)
    elif subtype == "sled":
        r = rng.uniform(0.01, 0.018)
        inset = rng.uniform(0.01, 0.05)
        zf = d / 2 - rng.uniform(0.02, 0.08)
        zb = -d / 2 + rng.uniform(0.0, 0.06)
        run_f = zf + rng.uniform(0.0, 0.08)
        run_b = zb - rng.uniform(0.0, 0.06)
        for sx in (-1, 1):
            x = sx * (w / 2 - inset)
            a.add(LEG, capsule((x, r, run_f), (x, h + OV, zf), r))
            a.add(LEG, capsule((x, r, run_b), (x, h + OV, zb), r))
            a.add(LEG, capsule((x, r * 0.85, run_f), (x, r * 0.85, run_b), r * 0.85))
        params.update(tube_radius=r)

    # ---- arms ------------------------------------------------------------------------------------
    if rng.random() < style["arms"]:
        ah = rng.uniform(0.16, 0.25)
        aw, ath = rng.uniform(0.035, 0.07), rng.uniform(0.025, 0.045)
        z0, z1 = -d / 2 + bt * 0.5, d / 2 - rng.uniform(0.0, 0.06)
        y_arm = h + t + ah
        for sx in (-1, 1):
            x = sx * (w / 2 - aw / 2 - rng.uniform(0.004, 0.02))
            a.add(ARM, box((x, y_arm, (z0 + z1) / 2), (aw, ath, z1 - z0)))
            pz = z1 - aw * 0.7
            a.add(ARM, box((x, h + t + (ah - OV) / 2 - OV / 2, pz), (aw * 0.6, ah + OV, aw * 0.6)))
        params["arms"] = True
    return a, params
