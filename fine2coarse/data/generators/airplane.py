"""airplane.py
-----------
Procedural airplanes: body, wing, tail, engine (the parts of the ShapeNet-Part airplane benchmark).

Sub-types:
- ``airliner``  long fuselage, low swept tapered wings with dihedral, 2 or 4 engines on pylons,
                conventional tail or T-tail
- ``fighter``   short wide fuselage, mid-mounted highly swept (delta-like) wings with anhedral,
                single or twin canted fins, stabilisers or none; no external engines
- ``light``     stubby fuselage, straight wings (high or low), conventional tail or T-tail,
                no engines or two wing nacelles

The fuselage runs along z with the nose at +z; fuselage length about 1 (units are arbitrary
before normalisation; overlaps are 1% of the length).
"""

from __future__ import annotations

import numpy as np

from fine2coarse.data.parts import Assembly, box_points, cylinder, hull, rot_z, sphere, transform

PART_NAMES = ("body", "wing", "tail", "engine")
SUBTYPES = ("airliner", "fighter", "light")
BODY, WING, TAIL, ENGINE = range(4)


class Fuselage:
    """A convex fuselage: the hull of spheres at stations (z_i, centre height y_i, radius r_i)."""

    def __init__(self, z, y, r):
        self.z, self.y, self.r = (np.asarray(v, float) for v in (z, y, r))

    def solid(self):
        from manifold3d import Manifold

        return Manifold.batch_hull([sphere((0, yi, zi), ri, 20) for zi, yi, ri in zip(self.z, self.y, self.r)])

    def at(self, z: float) -> tuple[float, float]:
        """Centre height and a radius that lies inside the hull at station z."""
        return float(np.interp(z, self.z, self.y)), float(np.interp(z, self.z, self.r))


def surface(root_center, root_chord, root_thick, tip_center, tip_chord, tip_thick, thin=1e-3, vertical=False):
    """A tapered lifting surface: hull of a thin root section and a thin tip section.

    Horizontal surfaces have sections thin in x (chord along z, thickness along y); vertical ones
    (fins) are thin in y (chord along z, thickness along x).
    """
    if vertical:
        r = box_points(root_center, (root_thick, thin, root_chord))
        t = box_points(tip_center, (tip_thick, thin, tip_chord))
    else:
        r = box_points(root_center, (thin, root_thick, root_chord))
        t = box_points(tip_center, (thin, tip_thick, tip_chord))
    return hull(np.concatenate([r, t]))


def generate(rng: np.random.Generator, subtype: str):
    a = Assembly(PART_NAMES)
    L = rng.uniform(0.9, 1.1)
    if subtype == "airliner":
        R = L * rng.uniform(0.045, 0.065)
        span, c_r = L * rng.uniform(0.85, 1.1), L * rng.uniform(0.15, 0.22)
        taper, sweep, dih = rng.uniform(0.22, 0.4), np.radians(rng.uniform(22, 35)), np.radians(rng.uniform(3, 7))
        y_w, z_le = -0.5 * R, L * rng.uniform(0.05, 0.12)
        tail_up = 0.6 * R
    elif subtype == "fighter":
        R = L * rng.uniform(0.06, 0.085)
        span, c_r = L * rng.uniform(0.5, 0.75), L * rng.uniform(0.32, 0.48)
        taper, sweep, dih = rng.uniform(0.08, 0.3), np.radians(rng.uniform(38, 58)), np.radians(rng.uniform(-6, 0))
        y_w, z_le = 0.0, L * rng.uniform(0.1, 0.18)
        tail_up = 0.1 * R
    elif subtype == "light":
        R = L * rng.uniform(0.065, 0.09)
        span, c_r = L * rng.uniform(1.1, 1.45), L * rng.uniform(0.12, 0.17)
        taper, sweep, dih = rng.uniform(0.55, 1.0), np.radians(rng.uniform(0, 6)), np.radians(rng.uniform(1, 7))
        y_w = (0.55 if rng.random() < 0.5 else -0.5) * R
        z_le = L * rng.uniform(0.12, 0.2)
        tail_up = 0.4 * R
    else:
        raise ValueError(f"airplane: unknown subtype {subtype!r}; expected one of {SUBTYPES}")
    params = dict(length=L, span=span, sweep_deg=float(np.degrees(sweep)), dihedral_deg=float(np.degrees(dih)))

    # ---- body ------------------------------------------------------------------------------------
    fz = np.array([-0.5, -0.36, -0.22, 0.3, 0.42, 0.48, 0.5]) * L
    fr = np.array([0.14, 0.6, 1.0, 1.0, 0.8, 0.4, 0.1]) * R
    fy = np.array([tail_up, tail_up * 0.4, 0.0, 0.0, -0.05 * R, -0.15 * R, -0.2 * R])
    if subtype == "fighter":  # wider, longer nose
        fr = np.array([0.5, 0.8, 1.0, 0.9, 0.6, 0.3, 0.08]) * R
    body = Fuselage(fz, fy, fr)
    a.add(BODY, body.solid())

    # ---- wings -----------------------------------------------------------------------------------
    x0 = 0.3 * R
    t_r, t_t = 0.12 * c_r, 0.10 * c_r * taper
    half = span / 2

    def wing_at(x):  # leading-edge z, height y, chord and thickness of the wing at |x|
        u = (abs(x) - x0) / (half - x0)
        return (z_le - (abs(x) - x0) * np.tan(sweep), y_w + (abs(x) - x0) * np.tan(dih),
                c_r + u * (c_r * taper - c_r), t_r + u * (t_t - t_r))

    for sx in (-1, 1):
        zt, yt, ct, tt = wing_at(half)
        a.add(WING, surface((sx * x0, y_w, z_le - c_r / 2), c_r, t_r, (sx * half, yt, zt - ct / 2), ct, tt))

    # ---- engines ---------------------------------------------------------------------------------
    n_eng = {"airliner": int(rng.choice([2, 4])), "fighter": 0, "light": int(rng.choice([0, 2]))}[subtype]
    if n_eng:
        stations = [0.32] if n_eng == 2 else [0.25, 0.52]
        re = R * rng.uniform(0.35, 0.5) * (0.8 if subtype == "light" else 1.0)
        for f in stations:
            for sx in (-1, 1):
                x = sx * (x0 + f * (half - x0))
                zl, yl, cl, tl = wing_at(x)
                le = cl * rng.uniform(0.6, 0.9) if subtype == "airliner" else cl * 1.2
                if subtype == "airliner":
                    yc = yl - tl / 2 - re * rng.uniform(1.1, 1.5)
                    a.add(ENGINE, cylinder((x, yc, zl - 0.65 * le), (x, yc, zl + 0.35 * le), re, re * 0.9, segments=20))
                    pylon = np.concatenate([  # from inside the nacelle up into the wing
                        box_points((x, yc + re * 0.5, zl - 0.3 * le), (re * 0.25, 1e-3, 0.6 * le)),
                        box_points((x, yl, zl - 0.35 * cl), (re * 0.25, 1e-3, 0.5 * cl)),
                    ])
                    a.add(ENGINE, hull(pylon))
                else:  # a nacelle through the wing
                    a.add(ENGINE, cylinder((x, yl, zl - 0.7 * le), (x, yl, zl + 0.3 * le), re, re * 0.7, segments=20))
    params["engines"] = n_eng

    # ---- tail ------------------------------------------------------------------------------------
    fin_c = L * rng.uniform(0.12, 0.2) * (1.4 if subtype == "fighter" else 1.0)
    fin_h = L * rng.uniform(0.1, 0.16) * (0.8 if subtype == "fighter" else 1.0)
    fin_sweep = np.radians(rng.uniform(25, 45))
    fin_taper = rng.uniform(0.35, 0.7)
    z_fin = -0.5 * L + fin_c * 0.5 + 0.02 * L
    yc, rc = body.at(z_fin)
    tail_kind = {"airliner": rng.choice(["conventional", "t_tail"]),
                 "fighter": rng.choice(["twin_fin", "single_fin"]),
                 "light": rng.choice(["conventional", "t_tail"])}[subtype]
    fin_t = 0.1 * fin_c

    def fin(x_root, cant=0.0):
        root = np.array([x_root, yc + 0.35 * rc, z_fin])
        tip = root + np.array([0, fin_h, -fin_h * np.tan(fin_sweep)])
        s = surface(root, fin_c, fin_t, tip, fin_c * fin_taper, fin_t * fin_taper, vertical=True)
        return transform(s, rot_z(cant), (0, 0, 0)) if cant else s, tip

    if tail_kind == "twin_fin":
        cant = np.radians(rng.uniform(10, 25))
        for sx in (-1, 1):
            root = np.array([sx * 0.45 * rc, yc + 0.45 * rc, z_fin])
            tip = root + np.array([sx * fin_h * np.sin(cant), fin_h * np.cos(cant), -fin_h * np.tan(fin_sweep)])
            a.add(TAIL, surface(root, fin_c, fin_t, tip, fin_c * fin_taper, fin_t * fin_taper, vertical=True))
        fin_tip = None
    else:
        solid, fin_tip = fin(0.0)
        a.add(TAIL, solid)

    has_stab = not (subtype == "fighter" and rng.random() < 0.35)
    if has_stab:
        s_span = span * rng.uniform(0.28, 0.4) * (1.2 if subtype == "fighter" else 1.0)
        s_c = fin_c * rng.uniform(0.6, 0.9)
        s_sweep = sweep * rng.uniform(0.7, 1.0)
        if tail_kind == "t_tail":
            y_s = fin_tip[1] - 0.6 * fin_t * fin_taper
            z_s = fin_tip[2] + 0.2 * s_c
            x_s = 0.2 * fin_t * fin_taper
        else:
            z_s = -0.5 * L + s_c * 0.5 + 0.03 * L
            y_s, r_s = body.at(z_s)
            x_s = 0.25 * r_s
        for sx in (-1, 1):
            tipx = sx * s_span / 2
            tipz = z_s - (s_span / 2) * np.tan(s_sweep)
            a.add(TAIL, surface((sx * x_s, y_s, z_s), s_c, 0.1 * s_c, (tipx, y_s + 0.02 * s_span, tipz),
                                s_c * 0.5, 0.05 * s_c))
    params.update(tail=str(tail_kind), stabilisers=bool(has_stab))
    return a, params
