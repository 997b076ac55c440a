"""parts.py
--------
Solid part builders and the labelled union that turns parts into one procedural shape.

Every procedural shape is a list of labelled solids (boxes, cylinders, capsules, ellipsoids, convex
hulls) united with manifold3d into one watertight manifold. manifold3d keeps, for every output
triangle, the id of the input solid it came from (`MeshGL.run_original_id` / `run_index`), which gives
an exact per-face part label.

The union rule (measured, see the platform notes): parts that touch only on a shared face plane or a
tangent surface give an output that is not manifold after vertex merging. So attachments always
*overlap* by a few millimetres (shapes are built in metres, before normalisation) and never share a
face plane. The builders below take their positions in metres; the generators keep that rule.

Conventions: y is up, the front of a shape faces +z, x is left-right. Builders return
`manifold3d.Manifold` objects; `Assembly` collects them with their part label.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# Circular segments of cylinders and spheres. DECISION: 16 keeps a chair around 2-4k triangles, far
# finer than the 1/128 evaluation grid needs, and the union stays at a few milliseconds.
SEGMENTS = 16


def _manifold():
    from manifold3d import Manifold

    return Manifold


def box(center, size):
    """Axis-aligned box with the given centre and full size (metres)."""
    return _manifold().cube(tuple(float(s) for s in size), True).translate(tuple(float(c) for c in center))


def rotation_to(direction) -> np.ndarray:
    """A rotation matrix (3, 3) that maps +z onto the unit vector `direction`."""
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(z, d)
    c = float(np.dot(z, d))
    if np.linalg.norm(v) < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    K = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + K + K @ K / (1 + c)  # Rodrigues' formula for the rotation z -> d


def transform(solid, R: np.ndarray, t) -> object:
    """Apply x -> R x + t to a solid."""
    m = np.zeros((3, 4))
    m[:, :3] = R
    m[:, 3] = t
    return solid.transform(m)


def cylinder(p0, p1, r0, r1=None, segments: int = SEGMENTS):
    """Cylinder (or cone frustum) from point p0 (radius r0) to p1 (radius r1)."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    h = float(np.linalg.norm(p1 - p0))
    c = _manifold().cylinder(h, float(r0), float(r0 if r1 is None else r1), segments)
    return transform(c, rotation_to(p1 - p0), p0)


def sphere(center, radius, segments: int = SEGMENTS):
    return _manifold().sphere(float(radius), segments).translate(tuple(float(c) for c in center))


def ellipsoid(center, radii, segments: int = SEGMENTS, R: np.ndarray | None = None):
    """Ellipsoid with semi-axes `radii` along x, y, z (then rotated by R about its centre)."""
    e = _manifold().sphere(1.0, segments).scale(tuple(float(r) for r in radii))
    return transform(e, np.eye(3) if R is None else R, center)


def capsule(p0, p1, r0, r1=None, segments: int = SEGMENTS):
    """Convex hull of a sphere of radius r0 at p0 and one of radius r1 at p1 (a limb segment)."""
    M = _manifold()
    return M.batch_hull([sphere(p0, r0, segments), sphere(p1, r0 if r1 is None else r1, segments)])


def hull(points):
    """Convex hull of points (K, 3)."""
    return _manifold().hull_points(np.asarray(points, dtype=np.float64))


def box_points(center, size) -> np.ndarray:
    """The 8 corners (8, 3) of an axis-aligned box, for building tapered hulls."""
    c, h = np.asarray(center, float), np.asarray(size, float) / 2
    signs = np.array([[(k >> i) & 1 for i in range(3)] for k in range(8)]) * 2 - 1
    return c + signs * h


def beam(p0, p1, width, height=None):
    """A prism with a horizontal square (width x height in x/z) cross-section from p0 to p1.

    Both end faces are horizontal (the hull of two axis-aligned flat squares), so a splayed leg
    stands flat on the floor.
    """
    height = width if height is None else height
    thin = 1e-3
    return hull(np.concatenate([box_points(p0, (width, thin, height)), box_points(p1, (width, thin, height))]))


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


# ---- curved and rounded parts (the variety corpus, generators/*_variety.py) ---------------------
def rounded_box(center, size, radius, segments: int = 8):
    """Box of full size `size` with edges and corners rounded by `radius` (hull of 8 corner spheres).

    radius is clipped to 0.45 of the smallest side, so the box keeps its size."""
    size = np.asarray(size, float)
    r = float(min(radius, 0.45 * size.min()))
    M = _manifold()
    corners = box_points(center, size - 2 * r)
    return M.batch_hull([M.sphere(r, segments).translate(tuple(c)) for c in corners])


def tube(points, radius, segments: int = 12):
    """A round tube along the polyline `points` (K, 3): one capsule per segment.

    DECISION: consecutive capsules alternate their radius by 1.5 %, so the spheres at a joint are
    nested rather than coincident (the union rule: never two surfaces on top of each other)."""
    P = np.asarray(points, float)
    keep = [0]  # drop points closer than half the radius to the last one kept (no sliver capsules)
    for k in range(1, len(P)):
        if np.linalg.norm(P[k] - P[keep[-1]]) > 0.5 * radius or k == len(P) - 1:
            keep.append(k)
    if len(keep) > 2 and np.linalg.norm(P[keep[-1]] - P[keep[-2]]) <= 0.5 * radius:
        keep.pop(-2)
    P = P[keep]
    M = _manifold()
    parts = [capsule(P[k], P[k + 1], radius * (1.0 + 0.015 * (k % 2)), segments=segments) for k in range(len(P) - 1)]
    return M.batch_boolean(parts, _optype().Add) if len(parts) > 1 else parts[0]


def _optype():
    from manifold3d import OpType

    return OpType


def arc(center, radius, a0, a1, n: int = 8) -> np.ndarray:
    """Points (n, 2) on a circle arc from angle a0 to a1 (radians) around the 2-D `center`."""
    a = np.linspace(a0, a1, n)
    return np.asarray(center, float) + radius * np.stack([np.cos(a), np.sin(a)], 1)


def rounded_path(points, radius: float, n: int = 5) -> np.ndarray:
    """The polyline (K, 3) with every inner corner replaced by a circular bend of `radius`
    (n points per bend), as a bent tube frame is made. -> (K', 3)."""
    P = np.asarray(points, float)
    out = [P[0]]
    for k in range(1, len(P) - 1):
        a, b, c = P[k - 1], P[k], P[k + 1]
        u, v = (a - b) / np.linalg.norm(a - b), (c - b) / np.linalg.norm(c - b)
        cos = float(np.clip(np.dot(u, v), -1, 1))
        half = np.arccos(cos) / 2
        if abs(np.sin(half)) < 1e-6 or half > np.radians(89.5):
            out.append(b)
            continue
        t = min(radius / np.tan(half), 0.45 * np.linalg.norm(a - b), 0.45 * np.linalg.norm(c - b))
        p0, p1 = b + u * t, b + v * t
        for s in np.linspace(0, 1, n):  # a quadratic Bezier through the corner: close to a circular bend
            out.append((1 - s) ** 2 * p0 + 2 * s * (1 - s) * b + s**2 * p1)
    out.append(P[-1])
    return np.asarray(out)


def extrude_profile(polygon, thickness: float, axis: str = "x", offset: float = 0.0):
    """A prism: the 2-D polygon (K, 2) extruded by `thickness`, centred at `offset` along `axis`.

    axis 'x': the polygon is a side view in (z, y) (a rocker, a sled runner, a side panel);
    axis 'y': a top view in (x, z) (a curved shell back, a table top);
    axis 'z': a front view in (x, y).
    The polygon must be simple; either orientation is accepted."""
    from manifold3d import CrossSection

    poly = np.asarray(polygon, float)
    area = 0.5 * np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1])
    if area < 0:
        poly = poly[::-1]
    solid = _manifold().extrude(CrossSection([poly]), float(thickness)).translate((0, 0, -thickness / 2))
    # columns: where the extrusion's u, v, w axes go (proper rotations, so the surface stays outward)
    R = {"x": np.array([[0, 0, -1], [0, 1, 0], [1, 0, 0]]),  # u -> z, v -> y, w -> -x
         "y": np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]]),  # u -> x, v -> z, w -> -y
         "z": np.eye(3)}[axis].astype(float)
    shift = {"x": (offset, 0, 0), "y": (0, offset, 0), "z": (0, 0, offset)}[axis]
    return transform(solid, R, shift)


def ring(center, radius: float, tube_radius: float, segments: int = 32, tube_segments: int = 10):
    """A torus around the vertical axis through `center` (a foot ring, a table rim)."""
    from manifold3d import CrossSection

    circle = CrossSection.circle(float(tube_radius), tube_segments).translate((float(radius), 0.0))
    solid = _manifold().revolve(circle, segments)  # around z, in the xy plane
    return transform(solid, rot_x(-np.pi / 2), center)


def elliptic_cylinder(center_bottom, radii, height: float, segments: int = 40):
    """A vertical cylinder with an elliptic cross-section (semi-axes radii = (rx, rz)) standing on
    `center_bottom` (an oval table top, an oval base)."""
    c = _manifold().cylinder(float(height), 1.0, 1.0, segments).scale((float(radii[0]), float(radii[1]), 1.0))
    return transform(c, rot_x(-np.pi / 2), center_bottom)  # z -> y, y -> -z


# -------------------------------------------------------------------------------------------------
@dataclass
class LabelledMesh:
    """One procedural (or imported) shape with a part label per face.

    vertices (V, 3) float64, faces (F, 3) int64, face_labels (F,) int16 index into part_names (-1 unknown).
    """

    vertices: np.ndarray
    faces: np.ndarray
    face_labels: np.ndarray
    part_names: tuple
    category: str = ""
    subtype: str = ""
    seed: int | None = None
    index: int | None = None
    parts_used: tuple = ()  # labels the generator put in (each must own faces in the output)
    params: dict = field(default_factory=dict)

    def to_trimesh(self):
        import trimesh

        return trimesh.Trimesh(self.vertices, self.faces, process=False)


class Assembly:
    """Collects labelled solids and unites them: `add(label, solid)`, then `build(...)`."""

    def __init__(self, part_names: tuple[str, ...]):
        self.part_names = tuple(part_names)
        self.solids: list = []
        self.labels: list[int] = []

    def add(self, label: int | str, *solids) -> None:
        if isinstance(label, str):
            label = self.part_names.index(label)
        for s in solids:
            if s.is_empty():
                raise ValueError(f"empty solid for part {self.part_names[label]!r}")
            self.solids.append(s)
            self.labels.append(int(label))

    def transform(self, R: np.ndarray, t=(0.0, 0.0, 0.0)) -> None:
        """Apply x -> R x + t to every solid added so far (a whole-body turn: a lying or tilted human)."""
        self.solids = [transform(s, np.asarray(R, dtype=np.float64), t) for s in self.solids]

    def build(self, **meta) -> LabelledMesh:
        """Union of all solids (manifold3d batch union) with the exact label of every output face."""
        from manifold3d import Manifold, OpType

        originals = [s.as_original() for s in self.solids]
        label_of_id = {s.original_id(): lab for s, lab in zip(originals, self.labels)}
        mesh = Manifold.batch_boolean(originals, OpType.Add).to_mesh()
        V = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3]
        F = np.asarray(mesh.tri_verts, dtype=np.int64)
        labels = np.full(len(F), -1, dtype=np.int16)
        run_index = np.asarray(mesh.run_index, dtype=np.int64) // 3  # vertex-index offsets -> triangles
        for k, oid in enumerate(mesh.run_original_id):
            labels[run_index[k] : run_index[k + 1]] = label_of_id.get(int(oid), -1)
        return LabelledMesh(V, F, labels, self.part_names, parts_used=tuple(sorted(set(self.labels))), **meta)
