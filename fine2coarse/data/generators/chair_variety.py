"""chair_variety.py
----------------
The chairs of the variety corpus (`generate_variety_shape`, corpus.py): the sub-types of real chair
collections beyond chair.py's three, with the same part labels (0 back, 1 seat, 2 leg, 3 arm).

Sub-types:
- ``armchair``    upholstered: rounded cushion, thick arms and back on a base, feet from hidden to tall
- ``sofa``        1.3-2.4 m wide, 1-3 seat and back cushions, arms (rarely none), short feet
- ``bench``       long plank or slatted seat on legs or two panel ends, with or without a back
- ``stool``       round or square seat on 3 or 4 splayed legs, rungs or none, no back
- ``bar_stool``   a tall stool on splayed legs or a column, with a foot ring, a low back or none
- ``office``      swivel chair: five-star base with casters, gas column, seat, back on a bar, arms or none
- ``folding``     X-frame sides of tubes, thin seat, back on posts
- ``cantilever``  one bent tube per side: floor runner, front bend, under the seat, up into the back
- ``shell``       a thin curved back shell over a thin seat, on wire legs or a tulip pedestal
- ``rocking``     four legs on two curved rockers, spindle or slatted back, arms or none
- ``high_chair``  a tall, strongly splayed chair with a footrest and a tray between the arms
- ``chunky``      a stylised seat: a slab 15-45 % of the seat height thick on four stout square legs, as low as
                  half its width, with no back (a stool) or a thick solid or framed one (the game-asset and toy
                  chairs of real collections; the stools' seats are 3-7 cm thick)
Labels follow ShapeNet-Part: everything below the seat that carries it is ``leg`` (feet, runners,
rockers, foot rings, columns, bases), cushions and seat frames ``seat``, back frames and cushions
``back``, arm rests, their posts and a high chair's tray ``arm``.

``chunky`` was added for the stylised stools of real collections: the KayKit stool of the real development chairs
(docs/real_meshes.md), a square slab on four stout legs and wider than tall, was abstracted as an armchair (back
and arms, far below the k-means boxes) by the chair network pre-trained without it.

Built in metres, y up, front at +z; overlaps of attached parts follow parts.py's union rule.
"""

from __future__ import annotations

import numpy as np

from fine2coarse.data.parts import (
    Assembly,
    arc,
    beam,
    box,
    capsule,
    cylinder,
    ellipsoid,
    extrude_profile,
    ring,
    rot_x,
    rot_y,
    rounded_box,
    rounded_path,
    transform,
    tube,
)

PART_NAMES = ("back", "seat", "leg", "arm")
SUBTYPES = ("armchair", "sofa", "bench", "stool", "bar_stool", "office", "folding", "cantilever", "shell",
            "rocking", "high_chair", "chunky")
BACK, SEAT, LEG, ARM = range(4)
OV = 0.012  # overlap of attached parts (metres)


def generate(rng: np.random.Generator, subtype: str):
    if subtype not in SUBTYPES:
        raise ValueError(f"chair: unknown variety subtype {subtype!r}; expected one of {SUBTYPES}")
    a = Assembly(PART_NAMES)
    params = globals()["_" + subtype](a, rng)
    return a, params


# ---- shared pieces -------------------------------------------------------------------------------
def _framed_back(a, rng, w, h_base, bh, bt, z_back, tilt, style=None):
    """A back standing on the seat's rear edge (base height h_base), tilted by `tilt` (radians)
    towards -z: solid (rounded), framed, slatted (vertical), ladder (horizontal) or spindles."""
    style = style or str(rng.choice(["solid", "framed", "slatted", "ladder", "spindle"]))
    R = rot_x(-tilt)
    pivot = np.array([0.0, h_base, z_back])

    def put(solid):
        return transform(solid, R, pivot)

    base = -OV * 1.5
    if style == "solid":
        a.add(BACK, put(rounded_box((0, (bh + base) / 2, 0), (w, bh - base, bt), rng.uniform(0.005, bt * 0.45))))
        return style
    pw = rng.uniform(0.025, 0.045)
    rail = rng.uniform(0.04, 0.10)
    for sx in (-1, 1):
        a.add(BACK, put(box((sx * (w / 2 - pw / 2), (bh + base) / 2, 0), (pw, bh - base, bt))))
    a.add(BACK, put(rounded_box((0, bh - rail / 2, 0), (w - pw, rail, bt * 0.85), 0.008)))
    inner = w - 2 * pw
    if style == "framed":
        a.add(BACK, put(box((0, bh * 0.5, 0), (inner + OV, bh * 0.55, bt * 0.4))))
    elif style == "slatted":
        n = int(rng.integers(2, 6))
        sw = inner / (2 * n + 1) * rng.uniform(0.8, 1.3)
        for k in range(n):
            x = -inner / 2 + inner * (k + 1) / (n + 1)
            a.add(BACK, put(box((x, (bh - rail / 2) / 2 + 0.01, 0), (sw, bh - rail / 2 - 0.02 + OV, bt * 0.5))))
    elif style == "ladder":
        n = int(rng.integers(2, 5))
        for k in range(n):
            y = bh * (0.25 + 0.5 * k / max(n - 1, 1))
            a.add(BACK, put(box((0, y, 0), (inner + OV, rng.uniform(0.03, 0.06), bt * 0.5))))
    else:  # spindles
        n = int(rng.integers(3, 8))
        r = rng.uniform(0.006, 0.011)
        for k in range(n):
            x = -inner / 2 + inner * (k + 1) / (n + 1)
            a.add(BACK, put(cylinder((x, -OV, 0), (x, bh - rail / 2, 0), r)))
    return style


def _four_legs(a, rng, w, d, h, lt, splay=0.0, inset=0.01, round_legs=None, label=LEG):
    """Four straight or splayed legs under a seat of width w, depth d whose underside is at h."""
    round_legs = rng.random() < 0.4 if round_legs is None else round_legs
    feet, tops = [], []
    for sx in (-1, 1):
        for sz in (-1, 1):
            xt, zt = sx * (w / 2 - lt / 2 - inset), sz * (d / 2 - lt / 2 - inset)
            xb, zb = xt + sx * splay, zt + sz * splay
            if round_legs:
                a.add(label, cylinder((xb, 0, zb), (xt, h + OV, zt), lt / 2 * rng.uniform(0.7, 1.0), lt / 2))
            else:
                a.add(label, beam((xb, 0.0005, zb), (xt, h + OV, zt), lt))
            feet.append((xb, zb))
            tops.append((xt, zt))
    return feet, tops


def _arms_on_posts(a, rng, w, d, y_seat, ah, z_back, label=ARM):
    aw, ath = rng.uniform(0.04, 0.08), rng.uniform(0.025, 0.05)
    z0, z1 = z_back, d / 2 - rng.uniform(0.0, 0.06)
    for sx in (-1, 1):
        x = sx * (w / 2 - aw / 2 - rng.uniform(0.004, 0.02))
        a.add(label, rounded_box((x, y_seat + ah, (z0 + z1) / 2), (aw, ath, z1 - z0), 0.01))
        pz = z1 - aw * 0.7
        a.add(label, box((x, y_seat + (ah - OV) / 2 - OV / 2, pz), (aw * 0.6, ah + OV, aw * 0.6)))


# ---- sub-types -----------------------------------------------------------------------------------
def _upholstered(a, rng, W, D, n_cushions, arms: bool):
    """Shared by armchair and sofa: feet, base, seat cushions, back (frame and cushions), arms."""
    fh = rng.uniform(0.015, 0.06) if rng.random() < 0.6 else rng.uniform(0.08, 0.2)  # visible foot height
    h = rng.uniform(0.38, 0.46)  # top of the seat cushion
    ct = rng.uniform(0.08, 0.16)  # cushion thickness
    aw = rng.uniform(0.08, 0.22) if arms else 0.0
    ah = h + rng.uniform(0.12, 0.26)  # arm top
    bt = rng.uniform(0.12, 0.25)  # back thickness
    bh = h + rng.uniform(0.28, 0.5)  # back top
    rr = rng.uniform(0.02, 0.06)  # rounding radius
    inner = W - 2 * aw
    # feet
    ft = rng.uniform(0.03, 0.06)
    for sx in (-1, 1):
        for sz in (-1, 1):
            x, z = sx * (W / 2 - ft - rr - 0.02), sz * (D / 2 - ft - rr - 0.02)  # under the flat of the base
            if fh > 0.07:  # tall tapered wooden feet, slightly splayed
                a.add(LEG, cylinder((x + sx * 0.02, 0, z + sz * 0.02), (x, fh + OV * 2, z), ft * 0.35, ft * 0.55))
            else:
                a.add(LEG, cylinder((x, 0, z), (x, fh + OV * 2, z), ft * 0.6, ft * 0.7))
    base_top = h - ct + OV
    a.add(SEAT, rounded_box((0, (fh + base_top) / 2, 0), (W - 0.02, base_top - fh, D - 0.01), rr))
    # seat cushions
    gap = rng.uniform(0.004, 0.012)
    cw = (inner - gap * (n_cushions + 1)) / n_cushions
    cz0, cz1 = -D / 2 + bt * 0.8, D / 2 - rng.uniform(0.0, 0.03)
    for k in range(n_cushions):
        x = -inner / 2 + gap + cw / 2 + k * (cw + gap)
        a.add(SEAT, rounded_box((x, h - ct / 2, (cz0 + cz1) / 2), (cw, ct, cz1 - cz0), min(rr * 1.5, ct * 0.45)))
    # back frame (between the arms or over the full width) and back cushions
    tilt = np.radians(rng.uniform(0, 14))
    R = rot_x(-tilt)
    bw = inner + 2 * OV if arms and rng.random() < 0.6 else W
    frame_t = bt * rng.uniform(0.45, 0.7)
    frame = rounded_box((0, (bh - fh) / 2, frame_t / 2), (bw, bh - fh, frame_t), rr)
    a.add(BACK, transform(frame, R, (0, fh, -D / 2)))
    if rng.random() < 0.7:  # loose back cushions leaning on the frame
        nb = n_cushions if rng.random() < 0.7 else 1
        bcw = (inner - gap * (nb + 1)) / nb
        bct = rng.uniform(0.08, 0.14)
        y0, y1 = h - ct * 0.3, bh - rng.uniform(0.0, 0.08)
        for k in range(nb):
            x = -inner / 2 + gap + bcw / 2 + k * (bcw + gap)
            c = rounded_box((x, (y0 + y1) / 2 - fh, frame_t + bct / 2 - OV), (bcw, y1 - y0, bct), bct * 0.4)
            a.add(BACK, transform(c, R, (0, fh, -D / 2)))
    if arms:
        arm_d = D * rng.uniform(0.85, 1.0)
        for sx in (-1, 1):
            x = sx * (W / 2 - aw / 2)
            down = fh if rng.random() < 0.7 else h - ct  # full-height arms or arms on the base's side
            a.add(ARM, rounded_box((x, (down + ah) / 2, -D / 2 + arm_d / 2), (aw, ah - down, arm_d), rr))
    return dict(width=W, depth=D, seat_height=h, foot_height=fh, arm_width=aw, back_top=bh, cushions=n_cushions)


def _armchair(a, rng):
    return _upholstered(a, rng, rng.uniform(0.65, 1.0), rng.uniform(0.65, 0.95), 1, True)


def _sofa(a, rng):
    W = rng.uniform(1.3, 2.4)
    n = int(np.clip(round(W / rng.uniform(0.55, 0.8)), 1, 3))
    return _upholstered(a, rng, W, rng.uniform(0.75, 1.0), n, rng.random() < 0.88)


def _bench(a, rng):
    W, D = rng.uniform(0.9, 1.9), rng.uniform(0.3, 0.48)
    h, t = rng.uniform(0.4, 0.48), rng.uniform(0.03, 0.06)
    slatted = rng.random() < 0.45
    if slatted:
        n = int(rng.integers(3, 6))
        gap = rng.uniform(0.008, 0.02)
        sd = (D - gap * (n - 1)) / n
        for k in range(n):
            z = -D / 2 + sd / 2 + k * (sd + gap)
            a.add(SEAT, rounded_box((0, h + t / 2, z), (W, t, sd), 0.006))
        for x in np.linspace(-W / 2 + 0.12, W / 2 - 0.12, 2 + int(W > 1.4)):  # battens under the slats
            a.add(SEAT, box((x, h - 0.02 + OV / 2, 0), (0.05, 0.04 + OV, D * 0.97)))
    else:
        a.add(SEAT, rounded_box((0, h + t / 2, 0), (W, t, D), rng.uniform(0.004, t * 0.45)))
    under = h  # supports reach into the seat (slats or plank) itself
    if rng.random() < 0.5:  # panel ends: a slab with an arch cut-out, seen from the side
        pt = rng.uniform(0.03, 0.06)
        arch = rng.uniform(0.2, 0.6) * D
        ah = rng.uniform(0.1, 0.3) * h
        zs = D / 2 * rng.uniform(0.85, 0.98)
        top = under + OV * 0.7  # not the battens' underside plane
        poly = np.concatenate([[[-zs, 0], [-arch / 2, 0]],
                               arc((0, 0), arch / 2, np.pi, 0, 9)[1:-1] * [1, 2 * ah / arch],
                               [[arch / 2, 0], [zs, 0], [zs, top], [-zs, top]]])
        for sx in (-1, 1):
            a.add(LEG, extrude_profile(poly, pt, "x", sx * (W / 2 - pt / 2 - rng.uniform(0.02, 0.15))))
        legs = "panels"
    else:
        n_pairs = 2 + int(W > 1.5 and rng.random() < 0.6)
        lt = rng.uniform(0.035, 0.06)
        for x in np.linspace(-W / 2 + lt / 2 + 0.04, W / 2 - lt / 2 - 0.04, n_pairs):
            for sz in (-1, 1):
                a.add(LEG, beam((x, 0.0005, sz * (D / 2 - lt / 2 - 0.02)),
                                (x, under + OV * 0.7, sz * (D / 2 - lt / 2 - 0.02)), lt))
            if rng.random() < 0.6:
                a.add(LEG, box((x, rng.uniform(0.08, 0.2), 0), (lt * 0.7, lt * 0.7, D - 2 * 0.02 - lt * 0.5)))
        legs = "legs"
    has_back = rng.random() < 0.5
    if has_back:
        _framed_back(a, rng, W * rng.uniform(0.9, 1.0), h + t, rng.uniform(0.3, 0.5), rng.uniform(0.025, 0.04),
                     -D / 2 + 0.025, np.radians(rng.uniform(5, 15)),
                     style=str(rng.choice(["ladder", "slatted", "solid"])))
    return dict(width=W, depth=D, seat_height=h, slatted=bool(slatted), supports=legs, back=bool(has_back))


def _splayed_legs(a, rng, n, rho_top, rho_bottom, h, r, phase):
    """n legs on a circle, from radius rho_top at height h (+OV) down to rho_bottom on the floor."""
    ends = []
    for k in range(n):
        ang = phase + 2 * np.pi * k / n
        c, s = np.sin(ang), np.cos(ang)
        top = (rho_top * c, h + OV, rho_top * s)
        foot = (rho_bottom * c, 0.0, rho_bottom * s)
        a.add(LEG, cylinder(foot, top, r * rng.uniform(0.7, 0.9), r))
        ends.append((np.array(foot), np.array(top)))
    return ends


def _stool_seat(a, rng, h, round_seat=None):
    t = rng.uniform(0.03, 0.07)
    round_seat = rng.random() < 0.65 if round_seat is None else round_seat
    if round_seat:
        r = rng.uniform(0.15, 0.22)
        if rng.random() < 0.4:  # a padded, domed top on a thin disc
            a.add(SEAT, cylinder((0, h, 0), (0, h + t * 0.6, 0), r * 0.98, segments=32))
            a.add(SEAT, ellipsoid((0, h + t * 0.5, 0), (r, t * 0.8, r), segments=24))
        else:
            a.add(SEAT, cylinder((0, h, 0), (0, h + t, 0), r, segments=32))
        half = r
    else:
        s = rng.uniform(0.28, 0.4)
        a.add(SEAT, rounded_box((0, h + t / 2, 0), (s, t, s * rng.uniform(0.85, 1.0)), rng.uniform(0.005, t * 0.45)))
        half = s / 2 * 0.85
    return t, half, bool(round_seat)


def _stool(a, rng):
    h = rng.uniform(0.42, 0.6)
    t, half, round_seat = _stool_seat(a, rng, h)
    n = int(rng.choice([3, 4]))
    r = rng.uniform(0.012, 0.025)
    rho_t = half * rng.uniform(0.55, 0.8)
    rho_b = rho_t + rng.uniform(0.0, 0.12)
    phase = rng.uniform(0, 2 * np.pi) if n == 3 else np.pi / 4
    ends = _splayed_legs(a, rng, n, rho_t, rho_b, h, r, phase)
    if rng.random() < 0.6:  # rungs between neighbouring legs
        y = rng.uniform(0.15, 0.4) * h
        f = y / (h + OV)
        pts = [foot + (top - foot) * f for foot, top in ends]
        for k in range(n):
            p0, p1 = pts[k], pts[(k + 1) % n]
            yk = y + (0.03 if k % 2 else 0.0)  # alternate rung heights (real stools drill them apart)
            a.add(LEG, cylinder(p0 + [0, yk - y, 0], p1 + [0, yk - y, 0], r * 0.55))
    return dict(seat_height=h, legs=n, round_seat=round_seat, splay=rho_b - rho_t)


def _bar_stool(a, rng):
    h = rng.uniform(0.62, 0.82)
    t, half, round_seat = _stool_seat(a, rng, h)
    yr = rng.uniform(0.22, 0.36)
    tr = rng.uniform(0.008, 0.014)
    if rng.random() < 0.55:  # four splayed legs with a foot ring through them
        r = rng.uniform(0.012, 0.022)
        rho_t, rho_b = half * rng.uniform(0.55, 0.8), half * rng.uniform(0.9, 1.4)
        _splayed_legs(a, rng, 4, rho_t, rho_b, h, r, np.pi / 4)
        rho = rho_b + (rho_t - rho_b) * yr / (h + OV)
        a.add(LEG, ring((0, yr, 0), rho, tr))
        base = "legs"
    else:  # a gas column on a disc base, the ring on spokes
        cr = rng.uniform(0.025, 0.04)
        br, bt = rng.uniform(0.18, 0.25), rng.uniform(0.015, 0.03)
        a.add(LEG, cylinder((0, 0, 0), (0, bt, 0), br, br * rng.uniform(0.85, 1.0), segments=32))
        a.add(LEG, cylinder((0, bt - OV, 0), (0, h + OV, 0), cr, cr * rng.uniform(0.8, 1.0), segments=16))
        rho = rng.uniform(0.16, 0.22)
        a.add(LEG, ring((0, yr, 0), rho, tr))
        n = int(rng.integers(2, 5))
        for k in range(n):
            ang = 2 * np.pi * k / n + np.pi / 4
            tip = np.array([np.sin(ang), 0, np.cos(ang)]) * rho
            a.add(LEG, cylinder((0, yr, 0), (tip[0], yr, tip[2]), tr * 0.8))
        base = "column"
    has_back = rng.random() < 0.4
    if has_back:  # a low curved backrest on two posts
        bh = rng.uniform(0.15, 0.3)
        pr = rng.uniform(0.008, 0.014)
        zb = -half * 0.75
        for sx in (-1, 1):
            a.add(BACK, cylinder((sx * half * 0.45, h + t * 0.5, zb), (sx * half * 0.45, h + t + bh, zb - 0.03), pr))
        R = half * rng.uniform(0.9, 1.1)
        span = rng.uniform(0.5, 0.9)
        outer = arc((0, 0), R, -np.pi / 2 - span, -np.pi / 2 + span, 12)
        inner = arc((0, 0), R - rng.uniform(0.012, 0.02), -np.pi / 2 + span, -np.pi / 2 - span, 12)
        band = extrude_profile(np.concatenate([outer, inner]), rng.uniform(0.05, 0.1), "y", h + t + bh)
        a.add(BACK, band.translate((0, 0, zb - 0.03 + R - 0.008)))
    return dict(seat_height=h, base=base, ring_height=yr, back=bool(has_back), round_seat=round_seat)


def _office(a, rng):
    n = int(rng.choice([5, 5, 4]))
    rw = rng.uniform(0.022, 0.035)  # caster wheel radius
    L = rng.uniform(0.26, 0.34)
    sw, sh = rng.uniform(0.03, 0.05), rng.uniform(0.025, 0.04)
    y_spoke = 2 * rw + rng.uniform(0.01, 0.03)
    hub_r = rng.uniform(0.035, 0.05)
    h = rng.uniform(0.42, 0.52)
    a.add(LEG, cylinder((0, y_spoke - sh * 0.3, 0), (0, y_spoke + sh + 0.03, 0), hub_r, hub_r * 0.8))
    cr = rng.uniform(0.018, 0.028)
    mech_h = rng.uniform(0.04, 0.07)
    a.add(LEG, cylinder((0, y_spoke + sh, 0), (0, h - mech_h + OV, 0), cr, cr, segments=16))
    phase = rng.uniform(0, 2 * np.pi)
    for k in range(n):
        ang = phase + 2 * np.pi * k / n
        d = np.array([np.sin(ang), 0, np.cos(ang)])
        a.add(LEG, transform(beam((0, 0, 0), (0, L, 0), sw, sh), _beam_frame(d), (0, y_spoke + sh / 2, 0)))
        tip = d * (L - sw * 0.4)
        a.add(LEG, cylinder((tip[0], y_spoke + sh / 2, tip[2]), (tip[0], rw, tip[2]), sw * 0.3))  # caster stem
        wheel = tip + d * rw * 0.3 + [0, rw, 0]
        a.add(LEG, transform(cylinder((0, 0, -rw * 0.45), (0, 0, rw * 0.45), rw, segments=14), rot_y(ang + np.pi / 2),
                             wheel))
    # mechanism and seat
    sw_, sd = rng.uniform(0.45, 0.55), rng.uniform(0.42, 0.52)
    st = rng.uniform(0.06, 0.1)
    a.add(LEG, box((0, h - mech_h / 2, -0.02), (0.16, mech_h, 0.2)))
    a.add(SEAT, rounded_box((0, h + st / 2 - OV, 0), (sw_, st, sd), rng.uniform(0.015, st * 0.45)))
    # back bar from under the seat, up behind the backrest, and the backrest
    tilt = np.radians(rng.uniform(5, 20))
    bh = rng.uniform(0.4, 0.7)
    bt = rng.uniform(0.04, 0.09)
    gap = rng.uniform(0.03, 0.12)
    zb = -sd / 2 - bt / 2 + 0.01
    _bar_w, bar_t = rng.uniform(0.04, 0.07), rng.uniform(0.015, 0.025)
    y_low = h - mech_h / 2
    z_bar = zb - bt / 2 - bar_t * 0.3  # the bar's axis, 0.7 of its radius inside the backrest
    bar = [(0, y_low, -0.05), (0, y_low, z_bar), (0, h + st + gap + bh * 0.35, z_bar - bh * 0.35 * np.tan(tilt))]
    a.add(BACK, tube(rounded_path(bar, 0.05), bar_t))
    y0 = h + st + gap
    bw = sw_ * rng.uniform(0.8, 1.0)
    rest = rounded_box((0, bh / 2, 0), (bw, bh, bt), rng.uniform(0.01, bt * 0.45))
    a.add(BACK, transform(rest, rot_x(-tilt), (0, y0, zb)))
    if rng.random() < 0.3:  # a headrest on a short stem
        hz = zb - (bh + 0.06) * np.sin(tilt)
        hy = y0 + (bh + 0.06) * np.cos(tilt)
        a.add(BACK, cylinder((0, y0 + bh * 0.8 * np.cos(tilt), zb - bh * 0.8 * np.sin(tilt)), (0, hy + 0.03, hz),
                             0.012))
        a.add(BACK, transform(rounded_box((0, 0.06, 0), (bw * 0.55, 0.12, bt), 0.03), rot_x(-tilt), (0, hy, hz)))
    has_arms = rng.random() < 0.6
    if has_arms:  # T-arms: a post from the seat's side and a pad
        ah = rng.uniform(0.18, 0.26)
        out = rng.uniform(0.0, 0.03)
        for sx in (-1, 1):
            x = sx * (sw_ / 2 + out)
            # a bracket from under the seat out to the post, the post, the pad
            a.add(ARM, box((sx * (sw_ / 2 - 0.06 + out / 2), h + 0.01, -0.01), (0.12 + out + 0.015, 0.02, 0.05)))
            a.add(ARM, beam((x, h, -0.02), (x, h + st + ah + OV, 0.0), 0.03, 0.05))
            a.add(ARM, rounded_box((x, h + st + ah + 0.012, 0.0), (0.07, 0.03, rng.uniform(0.2, 0.28)), 0.012))
    return dict(spokes=n, seat_height=h, back_height=bh, arms=bool(has_arms))


def _beam_frame(d):
    """Rotation (3, 3) that maps +y onto the horizontal unit vector d (a spoke along d)."""
    d = np.asarray(d, float)
    x = np.cross(d, [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    z = np.cross(x, d)
    return np.stack([x, d, z], 1)


def _folding(a, rng):
    w, d = rng.uniform(0.4, 0.48), rng.uniform(0.38, 0.46)
    h, t = rng.uniform(0.42, 0.47), rng.uniform(0.015, 0.03)
    r = rng.uniform(0.01, 0.016)
    a.add(SEAT, rounded_box((0, h + t / 2, 0), (w, t, d), t * 0.45))
    zf, zb = d / 2 + rng.uniform(0.0, 0.05), -d / 2 - rng.uniform(0.0, 0.05)
    for sx in (-1, 1):
        x0 = sx * (w / 2 + r * 0.2)
        x1 = x0 + sx * r * 1.6  # the two tubes of an X side by side, crossing at the pivot
        ya, za = (r, zf), (h + t * 0.3, -d / 2 + 0.03)
        yb, zb_ = (r, zb), (h + t * 0.3, d / 2 - 0.03)
        a.add(LEG, capsule((x0, ya[0], ya[1]), (x0, za[0], za[1]), r))
        a.add(LEG, capsule((x1, yb[0], yb[1]), (x1, zb_[0], zb_[1]), r))
        # the pivot where the two tubes cross (same height on both: they run between the same heights)
        sa, sb = (za[1] - ya[1]), (zb_[1] - yb[1])
        f = (yb[1] - ya[1]) / (sa - sb)
        py, pz = ya[0] + f * (za[0] - ya[0]), ya[1] + f * sa
        a.add(LEG, cylinder((x0 - sx * r * 0.5, py, pz), (x1 + sx * r * 0.5, py, pz), r * 1.3))
    for z in (zf, zb):  # floor bars between the sides
        a.add(LEG, cylinder((-(w / 2 + r * 1.8), r, z), ((w / 2 + r * 1.8), r, z), r * 0.8))
    bh = rng.uniform(0.3, 0.45)
    tilt = np.radians(rng.uniform(5, 15))
    for sx in (-1, 1):
        x = sx * (w / 2 + r * 0.2)
        a.add(BACK, capsule((x, h - 0.06, -d / 2 + 0.03), (x, h + t + bh, -d / 2 - bh * np.tan(tilt)), r * 0.95))
    panel_h = rng.uniform(0.1, 0.22)
    yp = h + t + bh - panel_h / 2 - 0.02
    zp = -d / 2 - (yp - h) * np.tan(tilt)
    a.add(BACK, transform(rounded_box((0, 0, 0), (w + 2 * r * 0.8, panel_h, 0.02), 0.008), rot_x(-tilt), (0, yp, zp)))
    return dict(seat_height=h, tube_radius=r, back_height=bh)


def _cantilever(a, rng):
    w, d = rng.uniform(0.42, 0.52), rng.uniform(0.4, 0.5)
    h, t = rng.uniform(0.42, 0.48), rng.uniform(0.02, 0.06)
    r = rng.uniform(0.01, 0.015)
    xs = w / 2 - rng.uniform(0.0, 0.03)
    zf = d / 2 - rng.uniform(0.0, 0.06)
    run_b = -d / 2 - rng.uniform(0.0, 0.08)
    run_f = zf + rng.uniform(0.02, 0.1)
    zb = -d / 2 + rng.uniform(0.02, 0.05)
    bh = rng.uniform(0.3, 0.45)
    tilt = np.radians(rng.uniform(5, 18))
    bend = rng.uniform(0.04, 0.09)
    for sx in (-1, 1):
        x = sx * xs
        path = [(x, r, run_b), (x, r, run_f), (x, h - r, zf + rng.uniform(-0.02, 0.03)), (x, h - r, zb)]
        a.add(LEG, tube(rounded_path(path, bend), r))
        top = (x, h + bh, zb - bh * np.tan(tilt))
        a.add(BACK, tube(rounded_path([(x, h - r, zb + 0.005), (x, h + 0.05, zb - 0.05 * np.tan(tilt)), top], bend),
                         r * 0.97))
    a.add(LEG, cylinder((-xs, r, run_b), (xs, r, run_b), r * 0.9))  # the rear floor bar
    a.add(SEAT, rounded_box((0, h + t / 2 - r * 0.4, (zf + zb) / 2 + 0.02), (w + 2 * r * 0.6, t, zf - zb + 0.06),
                            t * 0.45))
    ph = rng.uniform(0.15, min(0.35, bh - 0.05))
    yp = h + bh - ph / 2 - 0.01
    zp = zb - (yp - h) * np.tan(tilt) - r * 0.3
    a.add(BACK, transform(rounded_box((0, 0, 0), (w + 2 * r * 0.6, ph, 0.025), 0.01), rot_x(-tilt), (0, yp, zp)))
    return dict(seat_height=h, tube_radius=r, back_height=bh, runner_length=run_f - run_b)


def _shell(a, rng):
    w, d = rng.uniform(0.42, 0.52), rng.uniform(0.4, 0.48)
    h, t = rng.uniform(0.42, 0.47), rng.uniform(0.012, 0.02)
    a.add(SEAT, rounded_box((0, h + t / 2, 0), (w, t, d), t * 0.45, segments=8))
    # the back: a vertical band curved around the sitter (top view an arc), leaning back
    span = rng.uniform(0.45, 1.0)  # half-angle of the band
    R = (w / 2) / np.sin(span) * rng.uniform(0.95, 1.1)
    th = rng.uniform(0.012, 0.02)
    bh = rng.uniform(0.3, 0.45)
    cz = -d / 2 + R - 0.01  # the arc's centre lies in front of the back edge
    outer = arc((0, cz), R, -np.pi / 2 - span, -np.pi / 2 + span, 14)
    inner = arc((0, cz), R - th, -np.pi / 2 + span, -np.pi / 2 - span, 14)
    band = extrude_profile(np.concatenate([outer, inner]), bh + 0.02, "y", (bh + 0.02) / 2)
    tilt = np.radians(rng.uniform(5, 18))
    a.add(BACK, transform(band.translate((0, 0, d / 2)), rot_x(-tilt), (0, h + t * 0.4, -d / 2)))
    base = str(rng.choice(["wire", "wood", "tulip"]))
    if base == "tulip":
        br = rng.uniform(0.2, 0.27)
        a.add(LEG, cylinder((0, 0, 0), (0, 0.02, 0), br, br * 0.9, segments=32))
        a.add(LEG, cylinder((0, 0.015, 0), (0, h * 0.45, 0), br * 0.4, 0.03, segments=24))
        a.add(LEG, cylinder((0, h * 0.45 - OV, 0), (0, h + OV, 0), 0.03, 0.05, segments=24))
    else:
        r = rng.uniform(0.006, 0.01) if base == "wire" else rng.uniform(0.015, 0.022)
        splay = rng.uniform(0.02, 0.07)
        feet = []
        for sx in (-1, 1):
            for sz in (-1, 1):
                top = (sx * (w / 2 - 0.06), h + OV, sz * (d / 2 - 0.06))
                foot = (sx * (w / 2 - 0.06 + splay), 0.0, sz * (d / 2 - 0.06 + splay))
                a.add(LEG, cylinder(foot, top, r, r * (1.0 if base == "wire" else 1.3)))
                feet.append((np.array(foot), np.array(top)))
        if base == "wire":  # an eiffel cross brace between each pair of side legs
            y = h * 0.35
            for k0, k1 in ((0, 1), (2, 3)):
                f = y / (h + OV)
                p0 = feet[k0][0] + (feet[k0][1] - feet[k0][0]) * f
                p1 = feet[k1][0] + (feet[k1][1] - feet[k1][0]) * f
                a.add(LEG, cylinder(p0, p1, r * 0.8))
                a.add(LEG, cylinder(p0 + [0, 0.01, 0], feet[k1][1] - [0, 0.02, 0], r * 0.7))
    return dict(seat_height=h, shell_thickness=th, back_span_deg=float(np.degrees(span)), base=base)


def _rocking(a, rng):
    w, d = rng.uniform(0.45, 0.58), rng.uniform(0.42, 0.52)
    h, t = rng.uniform(0.38, 0.45), rng.uniform(0.03, 0.05)
    a.add(SEAT, rounded_box((0, h + t / 2, 0), (w, t, d), 0.01))
    Rr = rng.uniform(0.9, 1.6)  # rocker radius
    L = rng.uniform(0.75, 1.05)
    hb, tb = rng.uniform(0.03, 0.05), rng.uniform(0.02, 0.035)
    half = np.arcsin(L / 2 / Rr)
    bottom = arc((0, Rr), Rr, -np.pi / 2 - half, -np.pi / 2 + half, 16)
    top = arc((0, Rr), Rr - hb, -np.pi / 2 + half, -np.pi / 2 - half, 16)
    prof = np.concatenate([bottom, top])
    xs = w / 2 - rng.uniform(0.02, 0.05)
    lt = rng.uniform(0.025, 0.04)
    zoff = rng.uniform(-0.05, 0.05)
    for sx in (-1, 1):
        a.add(LEG, extrude_profile(prof + [zoff, 0], tb, "x", sx * xs))
        for sz in (-1, 1):
            z = sz * (d / 2 - lt / 2 - 0.02)
            y_rock = Rr - np.sqrt(Rr**2 - (z - zoff) ** 2) + hb * 0.5
            a.add(LEG, cylinder((sx * xs, y_rock, z), (sx * xs, h + OV, z), lt / 2 * 0.8, lt / 2))
    _framed_back(a, rng, w * rng.uniform(0.85, 0.97), h + t, rng.uniform(0.45, 0.7), rng.uniform(0.025, 0.04),
                 -d / 2 + 0.02, np.radians(rng.uniform(8, 20)),
                 style=str(rng.choice(["spindle", "slatted", "ladder", "solid"])))
    has_arms = rng.random() < 0.6
    if has_arms:
        _arms_on_posts(a, rng, w, d, h + t, rng.uniform(0.18, 0.25), -d / 2 + 0.03)
    return dict(seat_height=h, rocker_radius=Rr, rocker_length=L, arms=bool(has_arms))


def _high_chair(a, rng):
    w, d = rng.uniform(0.34, 0.42), rng.uniform(0.32, 0.4)
    h, t = rng.uniform(0.55, 0.75), rng.uniform(0.025, 0.04)
    a.add(SEAT, rounded_box((0, h + t / 2, 0), (w, t, d), 0.01))
    lt = rng.uniform(0.03, 0.045)
    splay = rng.uniform(0.08, 0.18)
    feet, tops = _four_legs(a, rng, w, d, h, lt, splay=splay, inset=0.01)
    yf = h - rng.uniform(0.22, 0.32)  # footrest between the front legs
    f = yf / (h + OV)
    (xb0, zb0), (xt0, zt0) = feet[1], tops[1]
    (xb1, zb1), (xt1, zt1) = feet[3], tops[3]
    p0 = np.array([xb0 + (xt0 - xb0) * f, yf, zb0 + (zt0 - zb0) * f])
    p1 = np.array([xb1 + (xt1 - xb1) * f, yf, zb1 + (zt1 - zb1) * f])
    a.add(LEG, box((p0 + p1) / 2 + [0, 0, 0.02], (abs(p1[0] - p0[0]) + lt, 0.02, 0.1)))
    a.add(LEG, cylinder(p0, p1, lt * 0.3))
    _framed_back(a, rng, w * 0.95, h + t, rng.uniform(0.3, 0.45), rng.uniform(0.02, 0.035), -d / 2 + 0.02,
                 np.radians(rng.uniform(5, 12)))
    ah = rng.uniform(0.15, 0.22)
    _arms_on_posts(a, rng, w, d, h + t, ah, -d / 2 + 0.03)
    tray_d = rng.uniform(0.2, 0.3)
    a.add(ARM, rounded_box((0, h + t + ah + 0.02, d / 2 + tray_d / 2 - 0.08), (w + 0.1, 0.025, tray_d), 0.01))
    return dict(seat_height=h, splay=splay, tray_depth=tray_d)


def _chunky(a, rng):
    W = rng.uniform(0.35, 0.6)
    D = W * rng.uniform(0.8, 1.1)
    total = W * rng.uniform(0.5, 1.1)  # seat top height: as low as half the width (the KayKit stool: 2/3)
    t = total * rng.uniform(0.15, 0.45)
    h = total - t
    a.add(SEAT, rounded_box((0, h + t / 2, 0), (W, t, D), rng.uniform(0.003, min(0.03, t * 0.4))))
    lt = min(W, D) * rng.uniform(0.12, 0.28)
    _four_legs(a, rng, W, D, h, lt, inset=rng.uniform(0.0, 0.03), round_legs=False)
    back = rng.random() < 0.5
    if back:
        bt = rng.uniform(0.05, 0.12)
        _framed_back(a, rng, W, h + t, rng.uniform(0.25, 0.55), bt, -D / 2 + bt / 2, np.radians(rng.uniform(0, 8)),
                     style=str(rng.choice(["solid", "framed"])))
    return dict(seat_height=total, seat_thickness=t, width=W, depth=D, leg=lt, back=bool(back))
