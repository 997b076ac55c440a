"""airplane_variety.py
-------------------
The airplanes of the variety corpus (`generate_variety_shape`): the sub-types of real aircraft
collections beyond airplane.py's three, with the same part labels (0 body, 1 wing, 2 tail, 3 engine).

Sub-types:
- ``prop_single``  a light aircraft with a nose propeller; high (with struts), mid or low wing;
                   conventional, T-, V- or cruciform tail
- ``prop_twin``    two wing nacelles with propellers; low or high wing; conventional or T-tail
- ``rear_jet``     a business jet / regional airliner: 2 or 3 engines on the rear fuselage, T-tail,
                   low wings with winglets or none
- ``widebody``     a long wide fuselage, long swept wings with 2 or 4 large engines on pylons
- ``glider``       a slender pod-and-boom fuselage, very long thin wings, T- or V-tail, no engine
- ``twin_boom``    a central pod with a pusher propeller, two tail booms and a tail between them
- ``delta``        a tailless delta wing with one fin, jet engines under the wing or buried
Wing position (high, mid, low), sweep, taper, dihedral, span and fuselage proportions vary
continuously. Labels follow ShapeNet-Part: booms and pods are ``body``; struts and winglets ``wing``;
fins, stabilisers and V-tails ``tail``; nacelles, pylons, spinners and propeller blades ``engine``.

The fuselage runs along z with the nose at +z; length about 1 (units arbitrary before normalisation).
"""

from __future__ import annotations

import numpy as np

from fine2coarse.data.generators.airplane import Fuselage, surface
from fine2coarse.data.parts import Assembly, box_points, cylinder, hull, rot_z, transform

PART_NAMES = ("body", "wing", "tail", "engine")
SUBTYPES = ("prop_single", "prop_twin", "rear_jet", "widebody", "glider", "twin_boom", "delta")
BODY, WING, TAIL, ENGINE = range(4)


def generate(rng: np.random.Generator, subtype: str):
    if subtype not in SUBTYPES:
        raise ValueError(f"airplane: unknown variety subtype {subtype!r}; expected one of {SUBTYPES}")
    a = Assembly(PART_NAMES)
    params = globals()["_" + subtype](a, rng)
    return a, params


# ---- shared pieces --------------------------------------------------------------------------------
def _body(L, R, profile, tail_up=0.5):
    """A Fuselage of length L and radius R: 'airliner' (long constant section), 'light' (stubby, tapering
    to the tail), 'glider' (a pod tapering into a thin boom)."""
    if profile == "airliner":
        fz = np.array([-0.5, -0.36, -0.22, 0.3, 0.42, 0.48, 0.5])
        fr = np.array([0.14, 0.6, 1.0, 1.0, 0.8, 0.4, 0.1])
    elif profile == "light":
        fz = np.array([-0.5, -0.3, -0.05, 0.2, 0.38, 0.46, 0.5])
        fr = np.array([0.18, 0.45, 0.85, 1.0, 0.9, 0.6, 0.3])
    else:  # glider
        fz = np.array([-0.5, -0.3, -0.05, 0.12, 0.3, 0.42, 0.5])
        fr = np.array([0.12, 0.17, 0.3, 0.9, 1.0, 0.7, 0.15])
    fy = np.interp(fz, [-0.5, -0.2, 0.5], [tail_up, 0.0, -0.1]) * R
    return Fuselage(fz * L, fy, fr * R)


class Wing:
    """A straight-tapered wing pair; `at(x)` gives leading-edge z, height y, chord, thickness at |x|."""

    def __init__(self, x0, half, z_le, y, c_r, taper, sweep, dih, t_ratio=0.12):
        self.x0, self.half, self.z_le, self.y = x0, half, z_le, y
        self.c_r, self.taper, self.sweep, self.dih, self.t_ratio = c_r, taper, sweep, dih, t_ratio

    def at(self, x):
        u = (abs(x) - self.x0) / (self.half - self.x0)
        c = self.c_r * (1 + u * (self.taper - 1))
        return (self.z_le - (abs(x) - self.x0) * np.tan(self.sweep), self.y + (abs(x) - self.x0) * np.tan(self.dih),
                c, self.t_ratio * c)

    def add(self, a, label=1):
        for sx in (-1, 1):
            zt, yt, ct, tt = self.at(self.half)
            a.add(label, surface((sx * self.x0, self.y, self.z_le - self.c_r / 2), self.c_r, self.t_ratio * self.c_r,
                                 (sx * self.half, yt, zt - ct / 2), ct, tt))

    def winglets(self, a, rng, label=1):
        zt, yt, ct, tt = self.at(self.half)
        h = rng.uniform(0.4, 0.9) * ct
        for sx in (-1, 1):
            root = np.array([sx * (self.half - tt * 0.3), yt, zt - ct / 2])
            tip = root + [sx * h * 0.25, h, -h * 0.6]
            a.add(label, surface(root, ct * 0.9, tt * 0.8, tip, ct * 0.4, tt * 0.4, vertical=True))


def _tail(a, rng, body, L, kind, fin_c, fin_h, sweep, x_offsets=(0.0,)):
    """Fin(s) and stabilisers at the rear of `body`: 'conventional', 't_tail', 'cruciform', 'v_tail'."""
    z_fin = -0.5 * L + fin_c * 0.5 + 0.02 * L
    fin_sweep = np.radians(rng.uniform(25, 45)) if sweep is None else sweep
    taper = rng.uniform(0.35, 0.75)
    ft = 0.1 * fin_c
    tips = []
    if kind == "v_tail":
        yc, rc = body.at(z_fin)
        dih = np.radians(rng.uniform(30, 45))
        span = fin_h * 1.3
        for sx in (-1, 1):
            root = np.array([sx * 0.2 * rc, yc + 0.3 * rc, z_fin])
            tip = root + [sx * span * np.cos(dih), span * np.sin(dih), -span * np.tan(fin_sweep) * 0.6]
            a.add(TAIL, surface(root, fin_c, ft, tip, fin_c * taper, ft * taper))
        return
    for x in x_offsets:
        yc, rc = body.at(z_fin)
        root = np.array([x, yc + 0.35 * rc, z_fin])
        tip = root + [0, fin_h, -fin_h * np.tan(fin_sweep)]
        a.add(TAIL, surface(root, fin_c, ft, tip, fin_c * taper, ft * taper, vertical=True))
        tips.append(tip)
    s_c = fin_c * rng.uniform(0.6, 0.9)
    if kind == "t_tail" or kind == "cruciform":
        f = 1.0 if kind == "t_tail" else rng.uniform(0.35, 0.6)
        tip = tips[0]
        root = np.array([0, 0, z_fin]) + [0, (yc + 0.35 * rc) + f * fin_h - (0.6 * ft * taper if f == 1.0 else 0.0),
                                          -f * fin_h * np.tan(fin_sweep) + 0.2 * s_c * f]
        y_s, z_s, x_s = root[1], root[2], 0.2 * ft
    else:
        z_s = z_fin - fin_c * 0.1
        y_s, r_s = body.at(z_s)
        x_s = 0.25 * r_s
    s_span = fin_h * rng.uniform(2.0, 3.2)
    s_sweep = fin_sweep * rng.uniform(0.4, 0.9)
    for sx in (-1, 1):
        a.add(TAIL, surface((sx * x_s, y_s, z_s), s_c, 0.1 * s_c,
                            (sx * s_span / 2, y_s + 0.02 * s_span, z_s - s_span / 2 * np.tan(s_sweep)),
                            s_c * 0.5, 0.05 * s_c))


def _propeller(a, rng, hub, radius, n_blades, spinner_r, facing=1.0):
    """A spinner and n blades in the plane z = hub z, facing +z (facing=1) or -z (a pusher)."""
    hub = np.asarray(hub, float)
    ls = spinner_r * rng.uniform(1.3, 2.0)
    a.add(ENGINE, cylinder(hub - [0, 0, facing * spinner_r * 0.3], hub + [0, 0, facing * ls], spinner_r,
                           spinner_r * 0.12, segments=16))
    chord, thick = radius * rng.uniform(0.12, 0.2), radius * 0.03
    phase = rng.uniform(0, np.pi)
    for k in range(n_blades):
        blade = hull(np.concatenate([box_points((spinner_r * 0.3, 0, 0), (1e-3, chord, thick)),
                                     box_points((radius, 0, 0), (1e-3, chord * 0.5, thick * 0.5))]))
        a.add(ENGINE, transform(blade, rot_z(phase + 2 * np.pi * k / n_blades), hub + [0, 0, facing * spinner_r * 0.3]))


def _jet(a, rng, x, wing, re, le_ratio=0.8):
    """A jet nacelle below the wing at span station x, on a pylon."""
    zl, yl, cl, tl = wing.at(x)
    le = cl * le_ratio
    yc = yl - tl / 2 - re * rng.uniform(1.1, 1.5)
    a.add(ENGINE, cylinder((x, yc, zl - 0.65 * le), (x, yc, zl + 0.35 * le), re, re * 0.9, segments=20))
    a.add(ENGINE, hull(np.concatenate([box_points((x, yc + re * 0.5, zl - 0.3 * le), (re * 0.25, 1e-3, 0.6 * le)),
                                       box_points((x, yl, zl - 0.35 * cl), (re * 0.25, 1e-3, 0.5 * cl))])))


def _wing_height(rng, R, position=None):
    position = position or str(rng.choice(["high", "mid", "low"]))
    return position, {"high": 0.6, "mid": 0.0, "low": -0.55}[position] * R


# ---- sub-types ------------------------------------------------------------------------------------
def _prop_single(a, rng):
    L = rng.uniform(0.9, 1.1)
    R = L * rng.uniform(0.06, 0.09)
    body = _body(L, R, "light", tail_up=rng.uniform(0.2, 0.6))
    a.add(BODY, body.solid())
    pos, y_w = _wing_height(rng, R)
    span = L * rng.uniform(1.1, 1.5)
    wing = Wing(0.3 * R, span / 2, L * rng.uniform(0.12, 0.22), y_w, L * rng.uniform(0.12, 0.18),
                rng.uniform(0.5, 1.0), np.radians(rng.uniform(0, 5)),
                np.radians(rng.uniform(0, 6) if pos != "high" else rng.uniform(-2, 2)))
    wing.add(a)
    if pos == "high" and rng.random() < 0.6:  # wing struts from the lower fuselage to mid span
        for sx in (-1, 1):
            xs = sx * span * rng.uniform(0.25, 0.35)
            zl, yl, cl, tl = wing.at(xs)
            a.add(WING, cylinder((sx * 0.5 * R, -0.5 * R, wing.z_le - 0.3 * wing.c_r), (xs, yl, zl - 0.4 * cl),
                                 0.012 * L))
    kind = str(rng.choice(["conventional", "t_tail", "v_tail", "cruciform"], p=[0.5, 0.2, 0.15, 0.15]))
    _tail(a, rng, body, L, kind, L * rng.uniform(0.12, 0.18), L * rng.uniform(0.1, 0.15), None)
    _propeller(a, rng, (0, body.at(0.5 * L)[0], 0.5 * L - 0.01 * L), L * rng.uniform(0.12, 0.18),
               int(rng.choice([2, 3, 4])), R * 0.35)
    return dict(length=L, span=span, wing=pos, tail=kind)


def _prop_twin(a, rng):
    L = rng.uniform(0.9, 1.1)
    R = L * rng.uniform(0.055, 0.08)
    body = _body(L, R, "light" if rng.random() < 0.5 else "airliner", tail_up=0.4)
    a.add(BODY, body.solid())
    pos, y_w = _wing_height(rng, R, str(rng.choice(["high", "low"])))
    span = L * rng.uniform(1.0, 1.4)
    wing = Wing(0.3 * R, span / 2, L * rng.uniform(0.1, 0.2), y_w, L * rng.uniform(0.11, 0.16), rng.uniform(0.45, 0.8),
                np.radians(rng.uniform(0, 6)), np.radians(rng.uniform(0, 6)))
    wing.add(a)
    re = R * rng.uniform(0.35, 0.5)
    xe = span / 2 * rng.uniform(0.25, 0.4)
    for sx in (-1, 1):
        x = sx * xe
        zl, yl, cl, tl = wing.at(x)
        ln = cl * rng.uniform(1.2, 1.7)
        a.add(ENGINE, cylinder((x, yl, zl - ln + 0.2 * cl), (x, yl, zl + 0.2 * cl), re * 0.6, re, segments=20))
        _propeller(a, rng, (x, yl, zl + 0.2 * cl), L * rng.uniform(0.1, 0.14), int(rng.choice([3, 4])), re * 0.7)
    kind = str(rng.choice(["conventional", "t_tail"]))
    _tail(a, rng, body, L, kind, L * rng.uniform(0.13, 0.19), L * rng.uniform(0.11, 0.16), None)
    return dict(length=L, span=span, wing=pos, tail=kind)


def _rear_jet(a, rng):
    L = rng.uniform(0.9, 1.1)
    R = L * rng.uniform(0.045, 0.065)
    body = _body(L, R, "airliner", tail_up=0.6)
    a.add(BODY, body.solid())
    span = L * rng.uniform(0.75, 1.05)
    wing = Wing(0.3 * R, span / 2, L * rng.uniform(0.02, 0.12), -0.5 * R, L * rng.uniform(0.13, 0.2),
                rng.uniform(0.25, 0.45), np.radians(rng.uniform(18, 35)), np.radians(rng.uniform(2, 6)))
    wing.add(a)
    if rng.random() < 0.5:
        wing.winglets(a, rng)
    n = int(rng.choice([2, 2, 3]))
    re = R * rng.uniform(0.4, 0.55)
    ze = -L * rng.uniform(0.22, 0.32)
    le = L * rng.uniform(0.12, 0.18)
    yc, rc = body.at(ze)
    for sx in (-1, 1):
        x = sx * (rc + re * 1.4)
        a.add(ENGINE, cylinder((x, yc + 0.3 * rc, ze - le / 2), (x, yc + 0.3 * rc, ze + le / 2), re, re * 0.85,
                               segments=20))
        a.add(ENGINE, hull(np.concatenate([box_points((x * 0.85, yc + 0.3 * rc, ze), (1e-3, re * 0.3, le * 0.5)),
                                           box_points((sx * rc * 0.3, yc + 0.3 * rc, ze),
                                                      (1e-3, re * 0.3, le * 0.6))])))
    fin_c, fin_h = L * rng.uniform(0.14, 0.2), L * rng.uniform(0.12, 0.17)
    if n == 3:  # a third engine at the fin's root
        z3 = ze - 0.05 * L
        y3, r3 = body.at(z3)
        a.add(ENGINE, cylinder((0, y3 + r3 * 0.9, z3 - le / 2), (0, y3 + r3 * 0.9, z3 + le / 2), re, re * 0.85,
                               segments=20))
    _tail(a, rng, body, L, "t_tail", fin_c, fin_h, None)
    return dict(length=L, span=span, engines=n)


def _widebody(a, rng):
    L = rng.uniform(0.95, 1.1)
    R = L * rng.uniform(0.055, 0.075)
    body = _body(L, R, "airliner", tail_up=0.6)
    a.add(BODY, body.solid())
    span = L * rng.uniform(0.9, 1.15)
    wing = Wing(0.3 * R, span / 2, L * rng.uniform(0.06, 0.14), -0.5 * R, L * rng.uniform(0.17, 0.24),
                rng.uniform(0.2, 0.35), np.radians(rng.uniform(28, 38)), np.radians(rng.uniform(4, 8)))
    wing.add(a)
    if rng.random() < 0.6:
        wing.winglets(a, rng)
    n = int(rng.choice([2, 4]))
    re = R * rng.uniform(0.45, 0.6)
    stations = [rng.uniform(0.28, 0.36)] if n == 2 else [rng.uniform(0.22, 0.3), rng.uniform(0.5, 0.6)]
    for f in stations:
        for sx in (-1, 1):
            _jet(a, rng, sx * (wing.x0 + f * (wing.half - wing.x0)), wing, re, rng.uniform(0.6, 0.9))
    _tail(a, rng, body, L, "conventional", L * rng.uniform(0.14, 0.2), L * rng.uniform(0.12, 0.17), None)
    return dict(length=L, span=span, engines=n)


def _glider(a, rng):
    L = rng.uniform(0.9, 1.1)
    R = L * rng.uniform(0.045, 0.06)
    body = _body(L, R, "glider", tail_up=rng.uniform(0.0, 0.4))
    a.add(BODY, body.solid())
    pos, y_w = _wing_height(rng, R, str(rng.choice(["high", "mid"])))
    span = L * rng.uniform(1.9, 2.6)
    z_le = L * rng.uniform(0.12, 0.22)
    wing = Wing(0.3 * R, span / 2, z_le, y_w, L * rng.uniform(0.07, 0.1), rng.uniform(0.3, 0.55),
                np.radians(rng.uniform(-2, 3)), np.radians(rng.uniform(1, 5)))
    wing.add(a)
    kind = str(rng.choice(["t_tail", "v_tail", "conventional"], p=[0.6, 0.25, 0.15]))
    _tail(a, rng, body, L, kind, L * rng.uniform(0.08, 0.12), L * rng.uniform(0.1, 0.14), None)
    return dict(length=L, span=span, wing=pos, tail=kind)


def _twin_boom(a, rng):
    L = rng.uniform(0.9, 1.1)
    R = L * rng.uniform(0.07, 0.1)
    pod = Fuselage(np.array([-0.02, 0.08, 0.3, 0.42, 0.5]) * L, np.zeros(5), np.array([0.5, 0.9, 1.0, 0.7, 0.2]) * R)
    a.add(BODY, pod.solid())
    span = L * rng.uniform(1.1, 1.5)
    z_le = L * rng.uniform(0.18, 0.26)
    c_r = L * rng.uniform(0.12, 0.16)
    pos, y_w = _wing_height(rng, R, str(rng.choice(["high", "mid"])))
    wing = Wing(0.3 * R, span / 2, z_le, y_w, c_r, rng.uniform(0.5, 0.9), np.radians(rng.uniform(0, 5)),
                np.radians(rng.uniform(0, 5)))
    wing.add(a)
    xb = span / 2 * rng.uniform(0.25, 0.4)
    rb = R * rng.uniform(0.25, 0.4)
    z_tail = -0.5 * L
    _, yb, _, _ = wing.at(xb)
    for sx in (-1, 1):
        boom = Fuselage(np.array([z_tail, z_le + 0.1 * L]), np.array([yb, yb]), np.array([rb * 0.7, rb]))
        a.add(BODY, boom.solid().translate((sx * xb, 0, 0)))
    fin_c, fin_h = L * rng.uniform(0.1, 0.15), L * rng.uniform(0.08, 0.13)
    taper = rng.uniform(0.5, 0.8)
    z_fin = z_tail + fin_c * 0.5 + 0.01 * L
    for sx in (-1, 1):
        root = np.array([sx * xb, yb + 0.3 * rb, z_fin])
        a.add(TAIL, surface(root, fin_c, 0.1 * fin_c, root + [0, fin_h, -fin_h * 0.4], fin_c * taper,
                            0.1 * fin_c * taper, vertical=True))
    y_s = yb + (fin_h if rng.random() < 0.4 else 0.3 * rb)
    s_c = fin_c * 0.8
    z_s = z_fin + (0.0 if y_s < yb + fin_h * 0.5 else -fin_h * 0.4)
    a.add(TAIL, hull(np.concatenate([box_points((0, y_s, z_s), (2 * xb + 0.02 * L, 0.1 * s_c, s_c)),
                                     box_points((0, y_s, z_s), (2 * xb + 0.02 * L, 0.05 * s_c, s_c * 1.05))])))
    _propeller(a, rng, (0, 0, -0.02 * L), L * rng.uniform(0.1, 0.14), int(rng.choice([2, 3])), R * 0.4, facing=-1.0)
    return dict(length=L, span=span, boom_offset=xb, wing=pos)


def _delta(a, rng):
    L = rng.uniform(0.9, 1.1)
    R = L * rng.uniform(0.04, 0.07)
    body = _body(L, R, "airliner" if rng.random() < 0.5 else "glider", tail_up=0.1)
    a.add(BODY, body.solid())
    c_r = L * rng.uniform(0.45, 0.6)
    span = L * rng.uniform(0.45, 0.7)
    z_le = L * rng.uniform(0.05, 0.2)
    sweep = np.arctan((c_r * rng.uniform(0.8, 0.95)) / (span / 2))
    wing = Wing(0.3 * R, span / 2, z_le, -0.2 * R, c_r, rng.uniform(0.05, 0.15), sweep, np.radians(rng.uniform(-3, 1)),
                t_ratio=0.05)
    wing.add(a)
    n = int(rng.choice([0, 2, 4]))
    if n:
        re = R * rng.uniform(0.35, 0.5)
        for f in ([0.3] if n == 2 else [0.25, 0.42]):
            for sx in (-1, 1):
                x = sx * (wing.x0 + f * (wing.half - wing.x0))
                zl, yl, cl, tl = wing.at(x)
                le = cl * 0.7
                yc = yl - tl / 2 - re * 0.8
                a.add(ENGINE, hull(np.concatenate([box_points((x, yc, zl - cl + le * 0.1), (re * 1.6, re * 1.6, 1e-3)),
                                                   box_points((x, yl, zl - cl * 0.2), (re * 1.2, tl, 1e-3))])))
    fin_c, fin_h = L * rng.uniform(0.2, 0.3), L * rng.uniform(0.12, 0.18)
    yc, rc = body.at(-0.5 * L + fin_c * 0.5 + 0.02 * L)
    root = np.array([0, yc + 0.35 * rc, -0.5 * L + fin_c * 0.5 + 0.02 * L])
    a.add(TAIL, surface(root, fin_c, 0.06 * fin_c, root + [0, fin_h, -fin_h * 0.9], fin_c * 0.3, 0.03 * fin_c,
                        vertical=True))
    return dict(length=L, span=span, engines=n, sweep_deg=float(np.degrees(sweep)))
