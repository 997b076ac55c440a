"""assembly.py
-----------
Random part assemblies for the class-agnostic corpus (the "any" networks): objects that are not chairs,
tables, airplanes or people, built from boxes, cylinders, cones, tori, plates and rods.

Sub-types (each with random proportions and optional parts):
- ``lamp``     a base (disc or block), a post, one or two arm rods, a cone shade at each arm's end
- ``mug``      a cylinder shell (hollow, with a bottom) and a torus handle, or a bowl-like cup without one
- ``vehicle``  a body, a cabin on it, four (or six) wheels, sometimes a spoiler
- ``shelf``    two side plates, 2-6 boards between them, a back plate or none, sometimes on four feet
- ``animal``   a torso, four legs, a neck, a head, a tail, sometimes ears or horns
- ``free``     2-12 random primitives of random size and orientation, each attached to one already placed

Every part touches the parts before it (it overlaps one of them), so the union is one watertight body;
attachments overlap by a few percent of the part's size and never share a face plane (parts.py's union
rule). DECISION: the labels are roles shared by the sub-types (PART_NAMES); a free assembly labels its
first part ``body`` and the others ``part``, so a label is a part kind, not a part instance.

Built y up, front at +z, standing on y = 0 (free assemblies: lowest point at y = 0), then scaled to a unit
bounding-box diagonal.
"""

from __future__ import annotations

import numpy as np

from fine2coarse.data.parts import Assembly, box, cylinder, ellipsoid, ring, rot_x, rot_y, rot_z

PART_NAMES = ("body", "leg", "arm", "head", "tail", "wheel", "base", "shade", "handle", "board", "side", "part")
SUBTYPES = ("lamp", "mug", "vehicle", "shelf", "animal", "free")
KINDS = ("box", "cylinder", "cone", "torus", "plate", "rod")  # the primitives of a free assembly


def generate(rng: np.random.Generator, subtype: str):
    if subtype not in SUBTYPES:
        raise ValueError(f"assembly: unknown subtype {subtype!r}; expected one of {SUBTYPES}")
    a = Assembly(PART_NAMES)
    params = globals()["_" + subtype](a, rng)
    lo, hi = _bounds(a.solids)
    s = 1.0 / float(np.linalg.norm(hi - lo))  # unit bounding-box diagonal, on the floor, centred in x and z
    a.transform(s * np.eye(3), -s * np.array([(lo[0] + hi[0]) / 2, lo[1], (lo[2] + hi[2]) / 2]))
    return a, {**params, "parts": len(a.solids)}


def _bounds(solids) -> tuple[np.ndarray, np.ndarray]:
    b = np.array([s.bounding_box() for s in solids])
    return b[:, :3].min(0), b[:, 3:].max(0)


def _lamp(a: Assembly, rng) -> dict:
    u = rng.uniform
    h_base = u(0.02, 0.06)
    if rng.random() < 0.6:
        a.add("base", cylinder((0, 0, 0), (0, h_base, 0), u(0.08, 0.2), segments=32))
    else:
        a.add("base", box((0, h_base / 2, 0), (u(0.15, 0.35), h_base, u(0.12, 0.3))))
    top = np.array([0.0, u(0.25, 1.4), 0.0])
    r = u(0.008, 0.02)
    a.add("arm", cylinder((0, h_base * 0.5, 0), top, r))
    arms = 1 + int(rng.random() < 0.35)
    for k in range(arms):
        yaw = u(-0.4, 0.4) + (np.pi if k else 0.0)  # the second arm to the other side
        up = u(-0.3, 0.9)
        d = np.array([np.sin(yaw) * np.cos(up), np.sin(up), np.cos(yaw) * np.cos(up)])
        end = top + d * u(0.15, 0.45)
        a.add("arm", cylinder(top - d * r, end, r * 0.9))
        rs = u(0.05, 0.14)
        hs = u(0.06, 0.2)
        down = np.array([0.0, -1.0, 0.0]) if rng.random() < 0.7 else d  # a hanging or a pointing shade
        a.add("shade", cylinder(end - down * hs * 0.3, end + down * hs * 0.7, u(0.02, 0.04), rs, segments=24))
    return dict(arms=arms)


def _mug(a: Assembly, rng) -> dict:
    u = rng.uniform
    R, H = u(0.035, 0.07), u(0.07, 0.16)
    wall = u(0.004, 0.01)
    handle = rng.random() < 0.85
    taper = 1.0 if handle else u(0.6, 1.0)  # a handle meets a straight wall; a cup without one may taper
    shell = cylinder((0, 0, 0), (0, H, 0), R * taper, R, segments=32) - cylinder(
        (0, u(0.006, 0.015), 0), (0, H + 0.01, 0), R * taper - wall, R - wall, segments=32)
    a.add("body", shell)
    if handle:
        hr, tr = H * u(0.25, 0.4), u(0.005, 0.012)
        torus = ring((0, 0, 0), hr, tr, segments=24, tube_segments=8)  # around y, in the xz plane
        torus = torus.transform(np.c_[rot_x(np.pi / 2), (R, H * u(0.4, 0.6), 0)])  # into the xy plane, at the wall
        keep = box((R + hr, 0, 0), (2 * hr + 0.5 * wall, 4 * H, 4 * hr))  # the C outside the cup, ends in the wall
        a.add("handle", torus ^ keep.translate((0, H / 2, 0)))
    return dict(handle=bool(handle))


def _vehicle(a: Assembly, rng) -> dict:
    u = rng.uniform
    L, W, Hb = u(2.5, 5.0), u(1.4, 2.2), u(0.4, 0.9)
    rw = u(0.25, 0.45)
    y0 = rw * u(0.4, 0.9)  # the body's underside
    a.add("body", box((0, y0 + Hb / 2, 0), (W, Hb, L)))
    hc = u(0.3, 0.55)
    a.add("body", box((0, y0 + Hb + hc / 2 - 0.03, u(-0.2, 0.15) * L), (W * u(0.75, 0.95), hc, L * u(0.3, 0.6))))
    axles = 2 + int(rng.random() < 0.2)
    tw = u(0.15, 0.3)
    for z in np.linspace(-(L / 2 - rw * 1.3), L / 2 - rw * 1.3, axles):
        for sx in (-1, 1):
            x0 = sx * (W / 2 - tw * 0.4)
            a.add("wheel", cylinder((x0, rw, z), (x0 + sx * tw, rw, z), rw, segments=24))
    if rng.random() < 0.3:
        a.add("part", box((0, y0 + Hb + 0.08, -L / 2 + 0.1), (W * 0.9, 0.04, 0.3)))  # a spoiler on two struts
        for sx in (-1, 1):
            a.add("part", box((sx * W * 0.3, y0 + Hb + 0.03, -L / 2 + 0.1), (0.05, 0.12, 0.05)))
    return dict(axles=axles)


def _shelf(a: Assembly, rng) -> dict:
    u = rng.uniform
    W, H, D = u(0.4, 1.6), u(0.4, 2.0), u(0.25, 0.5)
    t = u(0.015, 0.04)
    feet = rng.random() < 0.3
    y0 = u(0.05, 0.15) if feet else 0.0
    for sx in (-1, 1):
        a.add("side", box((sx * (W / 2 - t / 2), y0 + H / 2, 0), (t, H, D)))
    boards = int(rng.integers(2, 7))
    for y in np.linspace(y0 + t / 2 + 0.003, y0 + H - t / 2 - 0.003, boards):
        a.add("board", box((0, y, 0.002), (W - t, t * 0.9, D * 0.97)))
    if rng.random() < 0.5:
        a.add("board", box((0, y0 + H / 2, -D / 2 + t / 4 + 0.004), (W - t * 0.8, H * 0.98, t / 2)))  # a back plate
    if feet:
        for sx in (-1, 1):
            for sz in (-1, 1):
                a.add("leg", box((sx * (W / 2 - t / 2), y0 / 2 + 0.005, sz * D * 0.4), (t * 0.8, y0 + 0.01, t * 0.8)))
    return dict(boards=boards, feet=bool(feet))


def _animal(a: Assembly, rng) -> dict:
    u = rng.uniform
    L, Wt, Ht = u(0.4, 1.8), u(0.15, 0.5), u(0.15, 0.5)
    leg_h = u(0.15, 1.0) * max(L, 0.5)
    y = leg_h + Ht * 0.4  # torso centre
    if rng.random() < 0.5:
        a.add("body", ellipsoid((0, y, 0), (Wt / 2, Ht / 2, L / 2), segments=20))
    else:
        a.add("body", box((0, y, 0), (Wt, Ht, L)))
    lr = u(0.02, 0.08)
    for sz in (-1, 1):
        for sx in (-1, 1):
            p = np.array([sx * Wt * 0.3, y, sz * L * u(0.25, 0.33)])  # inside the torso
            foot = p + np.array([sx * u(0, 0.1), 0, sz * u(-0.05, 0.1)]) * leg_h
            foot[1] = 0.0
            a.add("leg", cylinder(foot, p, lr * u(0.6, 0.9), lr, segments=12))
    up = u(0.2, 1.3)  # the neck's rise from horizontal
    front = np.array([0.0, y + Ht * 0.1, L * 0.42])
    d = np.array([0.0, np.sin(up), np.cos(up)])
    neck_end = front + d * u(0.1, 0.6) * L
    a.add("body", cylinder(front - d * 0.02, neck_end, u(0.5, 1.0) * lr * 1.5, lr, segments=12))
    hs = u(0.08, 0.3) * max(L, 0.5)
    head_kind = "box" if rng.random() < 0.5 else "ellipsoid"
    hc = neck_end + np.array([0, 0.1 * hs, 0.3 * hs])
    a.add("head", box(hc, (hs * 0.7, hs * 0.7, hs)) if head_kind == "box"
          else ellipsoid(hc, (hs * 0.35, hs * 0.35, hs * 0.55), segments=16))
    if rng.random() < 0.4:  # ears or horns: two small cones on the head
        for sx in (-1, 1):
            base = hc + np.array([sx * hs * 0.2, hs * 0.25, -hs * 0.1])
            a.add("head", cylinder(base, base + np.array([sx * 0.3, 1, 0]) * hs * 0.5, hs * 0.1, hs * 0.02))
    back = np.array([0.0, y + Ht * 0.2, -L * 0.42])
    tail = rng.uniform(-0.9, 0.6)
    a.add("tail", cylinder(back, back + np.array([0, np.sin(tail), -np.cos(tail)]) * u(0.1, 0.6) * L,
                           lr * 0.6, lr * 0.2, segments=10))
    return dict(head=head_kind)


def _primitive(rng, kind: str, size: float):
    """A primitive of the free assemblies, about `size` across, centred at the origin, randomly oriented."""
    u = rng.uniform
    if kind == "box":
        s = box((0, 0, 0), size * u(0.2, 1.0, 3))
    elif kind == "plate":
        s = box((0, 0, 0), size * np.array([u(0.5, 1.0), u(0.03, 0.08), u(0.3, 1.0)]))
    elif kind in ("cylinder", "cone", "rod"):
        h = size * (u(1.0, 2.0) if kind == "rod" else u(0.3, 1.0))
        r = size * (u(0.03, 0.07) if kind == "rod" else u(0.15, 0.5))
        s = cylinder((0, 0, -h / 2), (0, 0, h / 2), r, r * u(0.0, 0.3) if kind == "cone" else r, segments=20)
    else:  # torus
        R = size * u(0.25, 0.5)
        s = ring((0, 0, 0), R, R * u(0.12, 0.35), segments=24, tube_segments=8)
    R = rot_z(u(0, 2 * np.pi)) @ rot_y(u(0, 2 * np.pi)) @ rot_x(u(0, 2 * np.pi))
    return s.transform(np.c_[R, np.zeros(3)])


def _vertices(solid) -> np.ndarray:
    return np.asarray(solid.to_mesh().vert_properties, dtype=np.float64)[:, :3]


def _free(a: Assembly, rng) -> dict:
    n = int(rng.integers(2, 13))
    kinds = [str(k) for k in rng.choice(KINDS, n)]
    for k, kind in enumerate(kinds):
        solid = _primitive(rng, kind, rng.uniform(0.15, 0.7) if k else 0.7)
        if k:
            solid = _attach(rng, solid, a.solids[int(rng.integers(0, k))])
        a.add("part" if k else "body", solid)
    return dict(kinds=kinds)


def _attach(rng, solid, old, tries: int = 20):
    """`solid` moved to overlap `old`: its extreme point in -d goes just inside old's extreme point in +d, for a
    random direction d, until the two share volume (at most `tries` directions)."""
    Vo, Vn = _vertices(old), _vertices(solid)
    for _ in range(tries):
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        p, q = Vo[np.argmax(Vo @ d)], Vn[np.argmin(Vn @ d)]
        depth = 0.2 * min(np.ptp(Vo @ d), np.ptp(Vn @ d))
        moved = solid.translate(tuple(p - q - d * depth))
        if (moved ^ old).volume() > 1e-3 * min(moved.volume(), old.volume()):
            return moved
    return moved  # apart: is_clean finds two bodies and generate_variety_shape draws the shape again
