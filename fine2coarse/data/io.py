"""io.py
-----
Reading shapes: meshes in any format trimesh reads, folders of them, the ShapeNetCore layout, and
ShapeNet-Part style labelled point clouds (.pts + .seg).

- `load_mesh(path)` -> `RawShape` (vertices, faces, optional per-face part labels from a
  ``NAME.parts.json`` sidecar, see labels.py). Scenes (GLB/GLTF, multi-object OBJ) are flattened into
  one mesh with their node transforms applied. OFF files that trimesh's reader refuses (polygon or
  colour records) go through a small fallback reader. Quads and polygons are fan-triangulated.
- `load_points(pts, seg=None)` -> `RawShape` with points and per-point labels and no faces.
- `discover(input)` -> the list of `Item`s that `fine2coarse prepare` works on.

Every problem raises `ShapeError` (a ValueError) whose message names the file and what was expected;
`fine2coarse prepare` turns it into a one-line skip reason.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fine2coarse.data.labels import SUFFIX as SIDECAR_SUFFIX
from fine2coarse.data.labels import read_sidecar, sidecar_path
from fine2coarse.files import TEMPORARY_MARKER

MESH_SUFFIXES = (".obj", ".off", ".ply", ".stl", ".glb", ".gltf")
POINT_SUFFIXES = (".pts",)

# ShapeNetCore synset ids of the 16 ShapeNet-Part categories (the paper uses airplane, chair, table).
SHAPENET_SYNSETS = {
    "02691156": "airplane", "02773838": "bag", "02954340": "cap", "02958343": "car", "03001627": "chair",
    "03261776": "earphone", "03467517": "guitar", "03624134": "knife", "03636649": "lamp",
    "03642806": "laptop", "03790512": "motorbike", "03797390": "mug", "03948459": "pistol",
    "04099429": "rocket", "04225987": "skateboard", "04379243": "table",
}
_SYNSET = re.compile(r"^\d{8}$")


class ShapeError(ValueError):
    """A shape that cannot be used; the message is the one-line reason (with the file name)."""


@dataclass
class RawShape:
    """A shape as read: vertices (V, 3) float64, faces (F, 3) int64 (F = 0 for point clouds),
    labels (F,) or, for point clouds, (V,) int16 part ids (-1 unknown), or None."""

    vertices: np.ndarray
    faces: np.ndarray
    labels: np.ndarray | None = None
    part_names: tuple = ()
    category: str = ""
    subtype: str = ""
    source: str = ""


@dataclass
class Item:
    """One input of `prepare`: a mesh file (kind 'mesh') or a point cloud (kind 'points')."""

    path: Path
    key: str  # stable id inside the input, e.g. 'chairs/chair_0003' or '03001627/1a2b...'
    kind: str = "mesh"
    seg: Path | None = None
    category: str = ""  # a hint from the layout (ShapeNet synset); '' when unknown


# -------------------------------------------------------------------------------------------------
def load_mesh(path: str | Path, labels: bool = True) -> RawShape:
    """Read one mesh file (and its part-label sidecar, when there is one)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such mesh file")
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise ShapeError(f"{path}: unsupported mesh format {path.suffix!r}; expected one of {list(MESH_SUFFIXES)}")
    if path.stat().st_size == 0:
        raise ShapeError(f"{path}: empty (0 bytes)")
    V, F = _read_mesh_arrays(path)
    shape = RawShape(V, F, source=str(path))
    side = sidecar_path(path)
    if labels and side.is_file():
        try:
            data = read_sidecar(side, num_faces=len(F))
        except ValueError as e:
            raise ShapeError(str(e)) from None
        shape.labels = data["face_labels"]
        shape.part_names = tuple(data["part_names"])
        shape.category = data["category"]
        shape.subtype = data["subtype"]
    return shape


def _read_mesh_arrays(path: Path) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    try:
        loaded = trimesh.load(path, process=False)
    except Exception as e:  # noqa: BLE001 - any reader failure is a reason to skip
        if path.suffix.lower() == ".off":
            return read_off(path)
        raise ShapeError(f"{path}: unreadable ({type(e).__name__}: {_first_line(e)})") from None
    if isinstance(loaded, trimesh.Scene):
        if not loaded.geometry:
            raise ShapeError(f"{path}: empty (no geometry could be read)")
        meshes = [g for g in loaded.dump() if isinstance(g, trimesh.Trimesh)]
        if not meshes:
            kinds = sorted({type(g).__name__ for g in loaded.geometry.values()})
            raise ShapeError(f"{path}: no faces (the file holds only {', '.join(kinds)})")
        V = np.concatenate([m.vertices for m in meshes])
        offsets = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
        F = np.concatenate([m.faces + o for m, o in zip(meshes, offsets)])
    elif isinstance(loaded, trimesh.Trimesh):
        V, F = loaded.vertices, loaded.faces
    else:
        raise ShapeError(f"{path}: no faces (read as a {type(loaded).__name__})")
    return np.asarray(V, dtype=np.float64).reshape(-1, 3), np.asarray(F, dtype=np.int64).reshape(-1, 3)


def read_off(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """A small OFF reader: OFF/COFF/NOFF headers, comments, polygons (fan-triangulated) and colour
    values after the vertex indices of a face. -> vertices (V, 3), faces (F, 3)."""
    path = Path(path)
    try:
        text = path.read_text(errors="replace")
    except OSError as e:
        raise ShapeError(f"{path}: unreadable ({e})") from None
    lines = [ln.split("#", 1)[0].strip() for ln in text.splitlines()]
    lines = [ln for ln in lines if ln]
    if not lines or not lines[0].upper().lstrip("CNST4").startswith("OFF"):
        raise ShapeError(f"{path}: unreadable (an OFF file starts with 'OFF', "
                         f"got {lines[0][:20] if lines else 'nothing'!r})")
    head = lines[0].split()
    rest = head[1:] if len(head) > 1 else []
    i = 1
    if not rest:
        rest = lines[1].split()
        i = 2
    try:
        nv, nf = int(rest[0]), int(rest[1])
        V = np.array([[float(x) for x in lines[i + k].split()[:3]] for k in range(nv)], dtype=np.float64).reshape(-1, 3)
        faces = []
        for k in range(nf):
            vals = lines[i + nv + k].split()
            n = int(vals[0])
            idx = [int(x) for x in vals[1 : 1 + n]]
            faces.extend([idx[0], idx[j], idx[j + 1]] for j in range(1, n - 1))
    except (IndexError, ValueError) as e:
        raise ShapeError(f"{path}: unreadable (malformed OFF record: {e})") from None
    F = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    return V, F


def load_points(path: str | Path, seg: str | Path | None = None) -> RawShape:
    """A ShapeNet-Part style point cloud: `.pts` has one 'x y z' line per point, `.seg` one integer
    label per point (1-based; 0 = unlabelled). DECISION: .seg files carry no part names, so label k
    becomes part id k - 1 named 'part_k'."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such point file")
    try:
        P = np.loadtxt(path, dtype=np.float64, ndmin=2)
    except ValueError as e:
        raise ShapeError(f"{path}: unreadable ('x y z' per line expected: {_first_line(e)})") from None
    if P.size == 0:
        raise ShapeError(f"{path}: empty (no points)")
    if P.shape[1] < 3:
        raise ShapeError(f"{path}: expected 3 coordinates per line, got {P.shape[1]}")
    P = P[:, :3]
    shape = RawShape(P, np.zeros((0, 3), dtype=np.int64), source=str(path))
    if seg is not None:
        seg = Path(seg)
        try:
            s = np.loadtxt(seg, dtype=np.int64, ndmin=1)
        except ValueError as e:
            raise ShapeError(f"{seg}: unreadable (one integer label per line expected: {_first_line(e)})") from None
        if len(s) != len(P):
            raise ShapeError(f"{seg}: {len(s)} labels for {len(P)} points in {path.name}")
        if len(s) and s.min() < 0:
            raise ShapeError(f"{seg}: labels must be >= 0 (0 = unlabelled), got {s.min()}")
        K = int(s.max()) if len(s) else 0
        shape.labels = (s - 1).astype(np.int16)
        shape.part_names = tuple(f"part_{k}" for k in range(1, K + 1))
    return shape


def _first_line(e: Exception) -> str:
    text = str(e).strip().splitlines()
    return text[0][:160] if text else type(e).__name__


# -------------------------------------------------------------------------------------------------
def shapenet_info(path: Path) -> tuple[str, str] | None:
    """(synset, model_id) when `path` sits in a ShapeNet layout (v2:
    `<synset>/<model_id>/models/model_normalized.obj`, v1: `<synset>/<model_id>/model.obj`,
    ShapeNet-Part: `<synset>/points/<model_id>.pts`), else None."""
    parts = path.parts
    for k in range(len(parts) - 2, -1, -1):
        if _SYNSET.match(parts[k]):
            below = parts[k + 1 :]
            if below and below[0] in ("points", "points_label"):
                return parts[k], path.stem
            return parts[k], below[0] if len(below) > 1 else path.stem
    return None


def discover(input: str | Path) -> list[Item]:
    """All shapes under `input` (a file or a folder, searched recursively), sorted by key.

    In a ShapeNetCore model folder only `models/model_normalized.obj` (v2) or `model.obj` (v1) is
    taken. A `.pts` file pairs with the `.seg` of the same name beside it or in the sibling
    `points_label/` folder (the ShapeNet-Part layout).
    """
    root = Path(input)
    if not root.exists():
        raise FileNotFoundError(f"{root}: no such file or folder")
    if root.is_file():
        files, base = [root], root.parent
    else:
        files = sorted(p for p in root.rglob("*") if p.is_file())
        base = root
    items: list[Item] = []
    for p in files:
        suffix = p.suffix.lower()
        if p.name.endswith(SIDECAR_SUFFIX) or TEMPORARY_MARKER in p.name:  # a writer's temporary file
            continue
        info = shapenet_info(p.resolve() if root.is_file() else p)
        if suffix in MESH_SUFFIXES:
            if info and p.parent.name == "models" and p.name != "model_normalized.obj":
                continue  # other files of a ShapeNet v2 model folder
            key = f"{info[0]}/{info[1]}" if info else _rel_key(p, base)
            items.append(Item(p, key, "mesh", category=SHAPENET_SYNSETS.get(info[0], "") if info else ""))
        elif suffix in POINT_SUFFIXES:
            seg = p.with_suffix(".seg")
            if not seg.is_file() and p.parent.name == "points":
                seg = p.parent.parent / "points_label" / (p.stem + ".seg")
            key = f"{info[0]}/{info[1]}" if info else _rel_key(p, base)
            items.append(Item(p, key, "points", seg=seg if seg.is_file() else None,
                              category=SHAPENET_SYNSETS.get(info[0], "") if info else ""))
    if root.is_file() and not items:
        raise ValueError(f"{root}: not a mesh or point file; expected one of {list(MESH_SUFFIXES + POINT_SUFFIXES)}")
    # the same key from two formats (chair.obj and chair.ply) gets the format appended, numbered when that name is
    # taken too (a.obj, a.ply and a_ply.obj): every shape has its own output names
    taken, used = {it.key for it in items}, set()
    for it in items:
        if it.key in used:
            base = f"{it.key}_{it.path.suffix.lstrip('.').lower()}"
            key, n = base, 2
            while key in used or key in taken:
                key, n = f"{base}_{n}", n + 1
            it.key = key
        used.add(it.key)
    return sorted(items, key=lambda it: it.key)


def _rel_key(p: Path, base: Path) -> str:
    rel = p.relative_to(base) if p.is_relative_to(base) else Path(p.name)
    return rel.with_suffix("").as_posix()
