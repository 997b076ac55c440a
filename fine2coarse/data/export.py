"""export.py
---------
Writing procedural shapes as mesh files with their part-label sidecar (`fine2coarse generate`).
"""

from __future__ import annotations

from pathlib import Path

from fine2coarse.data.labels import sidecar_path, write_sidecar
from fine2coarse.data.parts import LabelledMesh

FORMATS = ("ply", "obj", "off", "stl", "glb")


def write_mesh(path: str | Path, vertices, faces) -> None:
    """Write a triangle mesh atomically in the format of the file's suffix, keeping the face order."""
    import trimesh

    path = Path(path)
    fmt = path.suffix.lstrip(".").lower()
    if fmt not in FORMATS:
        raise ValueError(f"{path}: unsupported mesh format {fmt!r}; expected one of {list(FORMATS)}")
    data = trimesh.Trimesh(vertices, faces, process=False).export(file_type=fmt)
    from fine2coarse.files import atomic_write_bytes

    atomic_write_bytes(path, data if isinstance(data, bytes) else data.encode())


def write_shape(shape: LabelledMesh, path: str | Path) -> Path:
    """Write `shape` to `path` (mesh) and its ``.parts.json`` sidecar. -> the mesh path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_mesh(path, shape.vertices, shape.faces)
    write_sidecar(sidecar_path(path), shape.face_labels, shape.part_names, shape.category, shape.subtype,
                  seed=shape.seed, index=shape.index, params=shape.params)
    return path
