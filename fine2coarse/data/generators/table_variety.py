"""table_variety.py
----------------
The tables of the variety corpus (`generate_variety_shape`): the sub-types of real table collections
beyond table.py's three, with the same part labels (0 top, 1 support).

Sub-types:
- ``round``        a round or oval top on 3 or 4 legs, with a lower ring or none
- ``oval_pedestal`` an oval or long round-ended top on one or two columns with feet
- ``tripod``       a small round top on a short column and three splayed, curved legs
- ``desk``         a rectangular top on one or two drawer blocks (and legs on the open side)
- ``coffee``       a low table (30-45 cm), rectangular, round or oval, often with a lower shelf
- ``side``         a small high side table with a shelf, a drawer box or a single column
- ``glass_top``    a thin top on a tube frame (a rim under the top and four tube legs)
- ``panel``        a top on two slab ends (a waterfall or a desk with panel legs), with a back panel or none
- ``bar``          a high round table (95-110 cm) on a column with a disc base and a foot ring
- ``console``      long and narrow on four thin legs with a lower shelf
- ``chunky``       a low, stylised table: a top 12-35 % of the height thick on four stout square legs (the
                   game-asset and toy tables of real collections; the other sub-types' tops are 2-6 cm thick)

``chunky`` was added for the stylised low tables of real collections (game and toy furniture), on which the
table network trained without it scored far below the k-means boxes; the shipped table networks are pre-trained
with it (scripts/make_checkpoints.py; their scores: docs/results.md).
Everything below the top, shelves and drawers included, is ``support`` (ShapeNet-Part's table has
top and the leg structure; the lower shelf belongs to the structure).

Built in metres, y up, front at +z.
"""

from __future__ import annotations

import numpy as np

from fine2coarse.data.parts import (
    Assembly,
    arc,
    beam,
    box,
    cylinder,
    elliptic_cylinder,
    extrude_profile,
    ring,
    rounded_box,
    rounded_path,
    tube,
)

PART_NAMES = ("top", "support")
SUBTYPES = ("round", "oval_pedestal", "tripod", "desk", "coffee", "side", "glass_top", "panel", "bar", "console",
            "chunky")
TOP, SUPPORT = range(2)
OV = 0.012


def generate(rng: np.random.Generator, subtype: str):
    if subtype not in SUBTYPES:
        raise ValueError(f"table: unknown variety subtype {subtype!r}; expected one of {SUBTYPES}")
    a = Assembly(PART_NAMES)
    params = globals()["_" + subtype](a, rng)
    return a, params


# ---- tops and legs --------------------------------------------------------------------------------
def _top(a, rng, h, t, shape, W, D):
    """A top whose underside is at h: 'rect' (rounded corners), 'round' (diameter W) or 'oval' (W x D).
    -> (half_x, half_z) of a rectangle inside the top where legs can stand."""
    if shape == "round":
        a.add(TOP, cylinder((0, h, 0), (0, h + t, 0), W / 2, segments=40))
        return W / 2 / np.sqrt(2), W / 2 / np.sqrt(2)
    if shape == "oval":
        a.add(TOP, elliptic_cylinder((0, h, 0), (W / 2, D / 2), t, segments=48))
        return W / 2 / np.sqrt(2), D / 2 / np.sqrt(2)
    a.add(TOP, rounded_box((0, h + t / 2, 0), (W, t, D), min(t * 0.45, rng.uniform(0.003, 0.03))))
    return W / 2, D / 2


def _legs(a, rng, hx, hz, h, lt, inset, splay=0.0, round_legs=None):
    """Four legs under the corners of the rectangle (hx, hz), tops at h (+OV). -> [(foot, top)]."""
    round_legs = rng.random() < 0.4 if round_legs is None else round_legs
    ends = []
    for sx in (-1, 1):
        for sz in (-1, 1):
            top = np.array([sx * (hx - lt / 2 - inset), h + OV, sz * (hz - lt / 2 - inset)])
            foot = top * [1, 0, 1] + [sx * splay, 0, sz * splay]
            if round_legs:
                a.add(SUPPORT, cylinder(foot, top, lt / 2 * rng.uniform(0.6, 1.0), lt / 2))
            else:
                a.add(SUPPORT, beam(foot + [0, 0.0005, 0], top, lt))
            ends.append((foot, top))
    return ends


def _shelf(a, rng, ends, y, t, lt):
    """A lower shelf through four legs at height y (legs interpolate from foot to top)."""
    pts = np.array([foot + (top - foot) * (y / top[1]) for foot, top in ends])
    lo, hi = pts.min(0), pts.max(0)
    a.add(SUPPORT, box(((lo[0] + hi[0]) / 2, y, (lo[2] + hi[2]) / 2),
                       (hi[0] - lo[0] + lt * 0.6, t, hi[2] - lo[2] + lt * 0.6)))


# ---- sub-types ------------------------------------------------------------------------------------
def _round(a, rng):
    h, t = rng.uniform(0.68, 0.76), rng.uniform(0.025, 0.05)
    shape = "oval" if rng.random() < 0.35 else "round"
    W = rng.uniform(0.8, 1.3)
    D = W * rng.uniform(0.6, 0.8) if shape == "oval" else W
    hx, hz = _top(a, rng, h, t, shape, W, D)
    n = int(rng.choice([3, 4])) if shape == "round" else 4
    lt = rng.uniform(0.035, 0.07)
    splay = rng.uniform(0.0, 0.08)
    if n == 4:
        ends = _legs(a, rng, hx * 0.95, hz * 0.95, h, lt, 0.0, splay)
    else:
        ends = []
        rho = W / 2 * rng.uniform(0.55, 0.75)
        for k in range(3):
            ang = 2 * np.pi * k / 3 + np.pi
            d = np.array([np.sin(ang), 0, np.cos(ang)])
            top, foot = d * rho + [0, h + OV, 0], d * (rho + splay)
            a.add(SUPPORT, cylinder(foot, top, lt / 2 * 0.7, lt / 2))
            ends.append((foot, top))
    if rng.random() < 0.4:  # a ring of rails low between the legs
        y = rng.uniform(0.12, 0.3)
        pts = [foot + (top - foot) * (y / top[1]) for foot, top in ends]
        order = [0, 1, 3, 2] if n == 4 else [0, 1, 2]
        for k in range(n):
            a.add(SUPPORT, cylinder(pts[order[k]], pts[order[(k + 1) % n]], lt * 0.25))
    return dict(height=h, top=shape, legs=n, width=W)


def _oval_pedestal(a, rng):
    h, t = rng.uniform(0.7, 0.76), rng.uniform(0.03, 0.05)
    W = rng.uniform(1.2, 2.0)
    D = W * rng.uniform(0.45, 0.65)
    _top(a, rng, h, t, "oval", W, D)
    n = 1 if W < 1.5 or rng.random() < 0.3 else 2
    xs = [0.0] if n == 1 else [-W * 0.25, W * 0.25]
    r = rng.uniform(0.05, 0.1)
    feet = str(rng.choice(["disc", "cross", "bent"]))
    for x in xs:
        a.add(SUPPORT, cylinder((x, 0.02, 0), (x, h + OV, 0), r, r * rng.uniform(0.6, 1.0), segments=24))
        if feet == "disc":
            a.add(SUPPORT, elliptic_cylinder((x, 0, 0), (rng.uniform(0.2, 0.3), D * 0.35), rng.uniform(0.03, 0.05)))
        elif feet == "cross":
            L, fw = rng.uniform(0.25, 0.35), rng.uniform(0.05, 0.08)
            a.add(SUPPORT, box((x, 0.025, 0), (fw, 0.05, D * 0.8)))
            a.add(SUPPORT, box((x, 0.027, 0), (2 * L * 0.5, 0.054, fw * 0.95)))
        else:  # four bent feet from the column's foot, curving down to the floor
            fr = rng.uniform(0.015, 0.025)
            reach = rng.uniform(0.2, 0.3)
            for k in range(4):
                ang = np.pi / 4 + k * np.pi / 2
                d = np.array([np.sin(ang), 0, np.cos(ang)])
                path = [d * r * 0.3 + [x, 0.15, 0], d * reach * 0.5 + [x, 0.07, 0], d * reach + [x, fr, 0]]
                a.add(SUPPORT, tube(rounded_path(path, 0.08), fr))
            a.add(SUPPORT, cylinder((x, 0.0, 0), (x, 0.2, 0), r * 1.1, r, segments=24))
    return dict(height=h, width=W, depth=D, columns=n, feet=feet)


def _tripod(a, rng):
    h, t = rng.uniform(0.5, 0.72), rng.uniform(0.02, 0.04)
    W = rng.uniform(0.4, 0.7)
    _top(a, rng, h, t, "round", W, W)
    r = rng.uniform(0.025, 0.045)
    y_knee = h * rng.uniform(0.2, 0.4)
    a.add(SUPPORT, cylinder((0, y_knee - 0.02, 0), (0, h + OV, 0), r, r * rng.uniform(0.6, 0.9), segments=20))
    reach = rng.uniform(0.2, 0.35)
    lr = rng.uniform(0.012, 0.02)
    for k in range(3):
        ang = 2 * np.pi * k / 3 + np.pi
        d = np.array([np.sin(ang), 0, np.cos(ang)])
        path = [d * r * 0.3 + [0, y_knee, 0], d * reach * 0.45 + [0, y_knee * 0.5, 0], d * reach + [0, lr, 0]]
        a.add(SUPPORT, tube(rounded_path(path, 0.1), lr))
    return dict(height=h, width=W, reach=reach)


def _drawers(a, rng, x0, x1, y0, y1, z0, z1, n):
    """A drawer block (support) from x0..x1, y0..y1, z0..z1 with n drawer fronts and knobs."""
    a.add(SUPPORT, box(((x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2), (x1 - x0, y1 - y0, z1 - z0)))
    hgap = (y1 - y0) / n
    for k in range(n):
        yc = y0 + hgap * (k + 0.5)
        a.add(SUPPORT, box(((x0 + x1) / 2, yc, z1 - 0.004), (x1 - x0 - 0.03, hgap - 0.02, 0.018)))
        a.add(SUPPORT, cylinder(((x0 + x1) / 2, yc, z1), ((x0 + x1) / 2, yc, z1 + 0.025), 0.01))


def _desk(a, rng):
    h, t = rng.uniform(0.7, 0.76), rng.uniform(0.025, 0.04)
    W, D = rng.uniform(1.0, 1.7), rng.uniform(0.55, 0.8)
    _top(a, rng, h, t, "rect", W, D)
    bw = rng.uniform(0.35, 0.5)
    two = rng.random() < 0.4
    fb = rng.uniform(0.0, 0.06)  # block set back from the front
    y0 = rng.uniform(0.0, 0.12)
    y0 = y0 if y0 > 0.03 else 0.0  # a block that low stands on the floor (no feet)
    blocks = (-1, 1) if two else (int(rng.choice([-1, 1])),)
    for sx in blocks:
        x1 = sx * (W / 2 - 0.02)
        x0 = x1 - sx * bw
        _drawers(a, rng, min(x0, x1), max(x0, x1), y0, h + OV, -D / 2 + 0.02, D / 2 - 0.02 - fb,
                 int(rng.integers(1, 5)))
        if y0 > 0.03:  # the block stands on four short feet
            for fx in (min(x0, x1) + 0.03, max(x0, x1) - 0.03):
                for fz in (-D / 2 + 0.05, D / 2 - 0.05 - fb):
                    a.add(SUPPORT, cylinder((fx, 0, fz), (fx, y0 + OV, fz), 0.015))
    if not two:  # legs or a panel on the open side
        sx = -blocks[0]
        lt = rng.uniform(0.035, 0.06)
        if rng.random() < 0.5:
            for sz in (-1, 1):
                p = (sx * (W / 2 - lt / 2 - 0.02), 0.0005, sz * (D / 2 - lt / 2 - 0.02))
                a.add(SUPPORT, beam(p, (p[0], h + OV, p[2]), lt))
        else:
            a.add(SUPPORT, box((sx * (W / 2 - 0.03), (h + OV) / 2, 0), (0.03, h + OV, D - 0.04)))
    if rng.random() < 0.5:  # a modesty panel at the back
        a.add(SUPPORT, box((0, h - 0.15, -D / 2 + 0.04), (W - 0.08, 0.3, 0.018)))
    return dict(height=h, width=W, depth=D, drawer_blocks=len(blocks))


def _coffee(a, rng):
    h, t = rng.uniform(0.3, 0.45), rng.uniform(0.02, 0.06)
    shape = str(rng.choice(["rect", "rect", "round", "oval"]))
    W = rng.uniform(0.7, 1.3) if shape != "round" else rng.uniform(0.6, 1.0)
    D = W * rng.uniform(0.45, 0.7) if shape != "round" else W
    hx, hz = _top(a, rng, h, t, shape, W, D)
    lt = rng.uniform(0.03, 0.07)
    ends = _legs(a, rng, hx * (1.0 if shape == "rect" else 1.05), hz * (1.0 if shape == "rect" else 1.05), h, lt,
                 rng.uniform(0.0, 0.06), rng.uniform(0.0, 0.03))
    shelf = rng.random() < 0.55
    if shelf:
        _shelf(a, rng, ends, rng.uniform(0.06, 0.14), rng.uniform(0.015, 0.03), lt)
    return dict(height=h, top=shape, width=W, shelf=bool(shelf))


def _side(a, rng):
    h, t = rng.uniform(0.45, 0.65), rng.uniform(0.02, 0.04)
    shape = str(rng.choice(["rect", "round"]))
    W = rng.uniform(0.35, 0.6)
    D = W * rng.uniform(0.8, 1.0) if shape == "rect" else W
    hx, hz = _top(a, rng, h, t, shape, W, D)
    kind = str(rng.choice(["shelf", "drawer", "column"]))
    if kind == "column":
        r = rng.uniform(0.025, 0.04)
        a.add(SUPPORT, cylinder((0, 0.02, 0), (0, h + OV, 0), r, segments=20))
        a.add(SUPPORT, cylinder((0, 0, 0), (0, 0.03, 0), W * 0.4, segments=32))
    else:
        lt = rng.uniform(0.025, 0.045)
        ends = _legs(a, rng, hx, hz, h, lt, rng.uniform(0.0, 0.03), rng.uniform(0.0, 0.03))
        if kind == "shelf":
            _shelf(a, rng, ends, rng.uniform(0.08, h * 0.5), 0.02, lt)
        else:
            p = np.array([top for _, top in ends])
            x0, x1, z0, z1 = p[:, 0].min(), p[:, 0].max(), p[:, 2].min(), p[:, 2].max()
            _drawers(a, rng, x0, x1, h - rng.uniform(0.12, 0.2), h + OV, z0, z1, 1)
    return dict(height=h, top=shape, width=W, kind=kind)


def _glass_top(a, rng):
    h, t = rng.uniform(0.4, 0.76), rng.uniform(0.008, 0.014)
    shape = str(rng.choice(["rect", "rect", "round"]))
    W = rng.uniform(0.7, 1.6)
    D = W * rng.uniform(0.5, 0.9) if shape == "rect" else W
    hx, hz = _top(a, rng, h, t, shape, W, D)
    r = rng.uniform(0.01, 0.018)
    y = h - r + 0.003  # the rim's tubes reach 3 mm into the glass
    inset = rng.uniform(0.03, 0.1)
    if shape == "round":
        rho = W / 2 - inset
        a.add(SUPPORT, ring((0, y, 0), rho, r))
        corners = [np.array([rho * np.sin(ang), 0, rho * np.cos(ang)]) for ang in np.pi / 4 + np.arange(4) * np.pi / 2]
    else:
        xs, zs = hx - inset, hz - inset
        loop = [(-xs, y, -zs), (xs, y, -zs), (xs, y, zs), (-xs, y, zs), (-xs, y, -zs + 0.001)]
        a.add(SUPPORT, tube(rounded_path(loop, 0.03), r))
        corners = [np.array([sx * xs, 0, sz * zs]) for sx in (-1, 1) for sz in (-1, 1)]
    splay = rng.uniform(0.0, 0.05)
    for c in corners:
        out = c / np.linalg.norm(c) * splay
        a.add(SUPPORT, cylinder(c + out, c + [0, y, 0], r * 0.97))
    return dict(height=h, top=shape, width=W, glass=t)


def _panel(a, rng):
    h, t = rng.uniform(0.4, 0.76), rng.uniform(0.02, 0.05)
    W, D = rng.uniform(0.8, 1.8), rng.uniform(0.4, 0.8)
    _top(a, rng, h, t, "rect", W, D)
    pt = rng.uniform(0.02, 0.05)
    inset = rng.uniform(0.0, 0.15)
    cut = rng.random() < 0.5
    for sx in (-1, 1):
        x = sx * (W / 2 - pt / 2 - inset - 0.005)
        if cut:  # an arch cut out of the slab's foot
            zs, ah = D / 2 - 0.02, rng.uniform(0.05, 0.2)
            half = zs * rng.uniform(0.4, 0.8)
            poly = np.concatenate([[[-zs, 0], [-half, 0]], arc((0, 0), half, np.pi, 0, 9)[1:-1] * [1, ah / half],
                                   [[half, 0], [zs, 0], [zs, h + OV], [-zs, h + OV]]])
            a.add(SUPPORT, extrude_profile(poly, pt, "x", x))
        else:
            a.add(SUPPORT, box((x, (h + OV) / 2, 0), (pt, h + OV, D - 0.03)))
    back = rng.random() < 0.5
    if back:
        a.add(SUPPORT, box((0, h - 0.12, -D / 2 + 0.05), (W - 2 * inset - pt, 0.25, 0.018)))
    return dict(height=h, width=W, depth=D, arch=bool(cut), back_panel=bool(back))


def _bar(a, rng):
    h, t = rng.uniform(0.95, 1.1), rng.uniform(0.025, 0.04)
    W = rng.uniform(0.55, 0.8)
    shape = "round" if rng.random() < 0.7 else "rect"
    _top(a, rng, h, t, shape, W, W)
    r = rng.uniform(0.035, 0.06)
    a.add(SUPPORT, cylinder((0, 0.02, 0), (0, h + OV, 0), r, segments=20))
    br = rng.uniform(0.22, 0.3)
    a.add(SUPPORT, cylinder((0, 0, 0), (0, rng.uniform(0.025, 0.04), 0), br, br * 0.9, segments=32))
    yr, rho, tr = rng.uniform(0.2, 0.3), rng.uniform(0.15, 0.22), rng.uniform(0.01, 0.015)
    a.add(SUPPORT, ring((0, yr, 0), rho, tr))
    for k in range(3):
        ang = 2 * np.pi * k / 3
        a.add(SUPPORT, cylinder((0, yr, 0), (rho * np.sin(ang), yr, rho * np.cos(ang)), tr * 0.8))
    return dict(height=h, top=shape, width=W)


def _console(a, rng):
    h, t = rng.uniform(0.72, 0.85), rng.uniform(0.02, 0.04)
    W, D = rng.uniform(0.9, 1.6), rng.uniform(0.25, 0.4)
    _top(a, rng, h, t, "rect", W, D)
    lt = rng.uniform(0.02, 0.04)
    ends = _legs(a, rng, W / 2, D / 2, h, lt, rng.uniform(0.0, 0.04), 0.0)
    _shelf(a, rng, ends, rng.uniform(0.1, 0.3), rng.uniform(0.015, 0.025), lt)
    if rng.random() < 0.5:  # an apron with a drawer front
        a.add(SUPPORT, box((0, h - 0.05 + OV / 2, 0), (W - 0.08, 0.1 + OV, D - 0.06)))
    return dict(height=h, width=W, depth=D)


def _chunky(a, rng):
    total = rng.uniform(0.35, 0.8)
    t = total * rng.uniform(0.12, 0.35)
    h = total - t
    W = rng.uniform(0.6, 1.6)
    D = W * rng.uniform(0.5, 0.95)
    hx, hz = _top(a, rng, h, t, "rect", W, D)
    lt = min(W, D) * rng.uniform(0.08, 0.2)
    _legs(a, rng, hx, hz, h, lt, rng.uniform(0.0, 0.04), 0.0, round_legs=False)
    return dict(height=total, top_thickness=t, width=W, depth=D, leg=lt)
