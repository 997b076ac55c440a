"""table.py
--------
Procedural tables: top, support (the parts of the ShapeNet-Part table benchmark: top and the leg /
support structure below it).

Sub-types:
- ``four_legs``  rectangular or round top on four legs, optionally with an apron and a lower shelf rail
- ``pedestal``   round or square top on a central column with a disc or cross base
- ``trestle``    rectangular top on two trestle ends (post, foot, cleat) joined by a stretcher beam

Built in metres, y up, front at +z.
"""

from __future__ import annotations

import numpy as np

from fine2coarse.data.parts import Assembly, beam, box, cylinder

PART_NAMES = ("top", "support")
SUBTYPES = ("four_legs", "pedestal", "trestle")
TOP, SUPPORT = range(2)
OV = 0.012


def generate(rng: np.random.Generator, subtype: str):
    if subtype not in SUBTYPES:
        raise ValueError(f"table: unknown subtype {subtype!r}; expected one of {SUBTYPES}")
    # DECISION: top shapes correlate with the sub-type as in real collections (pedestal tables are
    # mostly small and round, trestle tables long), so that sub-types are discoverable by clustering.
    round_p, width, depth = {
        "four_legs": (0.2, (0.8, 1.4), (0.6, 0.9)),
        "pedestal": (0.7, (0.6, 0.9), None),  # None: a square top
        "trestle": (0.0, (1.4, 2.0), (0.7, 1.0)),
    }[subtype]
    a = Assembly(PART_NAMES)
    h = rng.uniform(0.62, 0.78)  # height of the top's underside
    t = rng.uniform(0.025, 0.06)
    round_top = rng.random() < round_p
    if round_top:
        rad = rng.uniform(0.35, 0.55)
        a.add(TOP, cylinder((0, h, 0), (0, h + t, 0), rad, segments=32))
        half_x = half_z = rad / np.sqrt(2)  # leg positions inside the disc
    else:
        W = rng.uniform(*width)
        D = W if depth is None else rng.uniform(*depth)
        a.add(TOP, box((0, h + t / 2, 0), (W, t, D)))
        half_x, half_z = W / 2, D / 2
    params = dict(height=h, round_top=bool(round_top))

    if subtype == "four_legs":
        lt = rng.uniform(0.035, 0.08)
        inset = rng.uniform(0.01, 0.08)
        xs, zs = half_x - lt / 2 - inset, half_z - lt / 2 - inset
        round_legs = rng.random() < 0.35
        for sx in (-1, 1):
            for sz in (-1, 1):
                if round_legs:
                    a.add(SUPPORT, cylinder((sx * xs, 0, sz * zs), (sx * xs, h + OV, sz * zs), lt / 2, lt * 0.4))
                else:
                    a.add(SUPPORT, beam((sx * xs, 0.0005, sz * zs), (sx * xs, h + OV, sz * zs), lt))
        if rng.random() < 0.5:  # apron just below the top, between the legs
            ah = rng.uniform(0.05, 0.12)
            at = lt * 0.5
            y = h - ah / 2 + OV / 2
            a.add(SUPPORT, box((0, y, zs), (2 * xs, ah + OV, at)), box((0, y, -zs), (2 * xs, ah + OV, at)))
            a.add(SUPPORT, box((xs, y - 0.003, 0), (at * 0.9, ah + OV - 0.01, 2 * zs)))
            a.add(SUPPORT, box((-xs, y - 0.003, 0), (at * 0.9, ah + OV - 0.01, 2 * zs)))
            params["apron"] = True
        if rng.random() < 0.3:  # low side rails
            y = rng.uniform(0.1, 0.25)
            for sx in (-1, 1):
                a.add(SUPPORT, cylinder((sx * xs, y, -zs), (sx * xs, y, zs), lt * 0.3))
            params["rails"] = True
    elif subtype == "pedestal":
        r = rng.uniform(0.04, 0.09)
        a.add(SUPPORT, cylinder((0, 0.02, 0), (0, h + OV, 0), r, r * rng.uniform(0.7, 1.0), segments=24))
        if rng.random() < 0.5:  # disc base
            a.add(SUPPORT, cylinder((0, 0, 0), (0, rng.uniform(0.03, 0.06), 0), rng.uniform(0.2, 0.35), segments=32))
            params["base"] = "disc"
        else:  # cross feet
            L, fw, fh = rng.uniform(0.25, 0.4), rng.uniform(0.05, 0.09), rng.uniform(0.04, 0.07)
            a.add(SUPPORT, box((0, fh / 2, 0), (2 * L, fh, fw)))
            a.add(SUPPORT, box((0, fh / 2 + 0.004, 0), (fw * 0.9, fh + 0.008, 2 * L * 0.95)))
            params["base"] = "cross"
        if rng.random() < 0.4:  # a mounting plate under the top
            a.add(SUPPORT, cylinder((0, h - 0.02, 0), (0, h + OV, 0), r * 2.2, segments=24))
    elif subtype == "trestle":
        pw, pt = rng.uniform(0.05, 0.12), rng.uniform(0.04, 0.08)
        xs = half_x - rng.uniform(0.08, 0.25)
        foot_l = 2 * half_z * rng.uniform(0.6, 0.9)
        fh = rng.uniform(0.04, 0.08)
        for sx in (-1, 1):
            x = sx * xs
            a.add(SUPPORT, box((x, fh + (h + OV - fh) / 2 - OV / 2, 0), (pt, h - fh + 2 * OV, pw)))  # post
            a.add(SUPPORT, box((x, fh / 2, 0), (pt * 1.3, fh, foot_l)))  # foot
            a.add(SUPPORT, box((x, h - fh * 0.4 + OV / 2, 0), (pt * 1.2, fh * 0.8 + OV, foot_l * 0.9)))  # cleat
        sy = rng.uniform(0.15, 0.45)
        a.add(SUPPORT, box((0, sy, 0), (2 * xs, rng.uniform(0.04, 0.08), pw * 0.6)))  # stretcher
        if rng.random() < 0.4:  # an X-trestle variant: diagonal braces on each end
            for sx in (-1, 1):
                for sz in (-1, 1):
                    p0 = (sx * xs, fh * 0.5, sz * foot_l * 0.35)
                    p1 = (sx * xs, h * 0.55, 0.0)
                    a.add(SUPPORT, cylinder(p0, p1, pt * 0.3))
            params["braces"] = True
    return a, params

