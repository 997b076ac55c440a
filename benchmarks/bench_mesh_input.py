"""One raw mesh -> network input, and `fine2coarse abstract MESH --out OUT --refine` end to end, one core.

The meshes: bundled procedural shapes (a chair, a table, a human) split into 20-60k faces by midpoint
subdivision (`trimesh.remesh.subdivide`, flat faces stay flat, as dense game and CAD models), written as OBJ, and
any meshes named by the environment variable F2C_BENCH_MESHES (a glob, e.g. real appliances and beds).

Per mesh:
- `<name>_faces`;
- `<name>_input_cpu_s`: CPU seconds of `inputs.mesh_shape(..., volume_points=True)` (what `abstract --refine`
  does to a raw mesh before the network sees it: read, clean, normalise, X_S, X_V from box candidates), median of
  `repeats`, after an untimed call (imports); and its stages (`_clean_s`, `_volume_box_s`: one call each), with
  what `prepare` spends beside them (`_occupancy_s`, `_surface_cells_s`, `_volume_s`: the 128^3 grid and the
  occupancy-guided X_V it stores);
- `<name>_abstract_wall_s`, `<name>_abstract_cpu_s`: the whole command `fine2coarse abstract MESH --out OUT` (a new
  process: imports, the default any.pt with refinement and its structure moves) with OMP_NUM_THREADS=1,
  wall-clock and CPU (user + system) seconds.

CPU seconds are what one core spends; wall-clock depends on what else the machine runs.
"""

from __future__ import annotations

import glob
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _meshes(tmp: Path, quick: bool) -> list[Path]:
    import trimesh

    from fine2coarse.data.generators import generate_shape

    out = []
    for cat in ("chair",) if quick else ("chair", "table", "human"):
        s = generate_shape(cat, 0, 0)
        V, F = np.asarray(s.vertices, float), np.asarray(s.faces)
        while len(F) < 20000:
            V, F = trimesh.remesh.subdivide(V, F)
        path = tmp / f"{cat}_{len(F) // 1000}k.obj"
        trimesh.Trimesh(V, F, process=False).export(path)
        out.append(path)
    extra = os.environ.get("F2C_BENCH_MESHES")
    if extra:
        out += [Path(p) for p in sorted(glob.glob(extra))]
    return out


def _cpu(fn) -> float:
    t = time.process_time()
    fn()
    return time.process_time() - t


def _stages(path: Path) -> dict:
    from fine2coarse.data.inside import occupancy_grid, surface_cells
    from fine2coarse.data.io import load_mesh
    from fine2coarse.data.normalize import apply_normalization, clean_mesh, normalization
    from fine2coarse.data.prepare import shape_rng
    from fine2coarse.data.sampling import sample_volume

    raw = load_mesh(path)
    V, F = np.asarray(raw.vertices, float), np.asarray(raw.faces)
    out = {"clean_s": _cpu(lambda: clean_mesh(V, F))}
    V2, F2, _ = clean_mesh(V, F)
    Vn = apply_normalization(V2, *normalization(V2, "y"))
    occ = []
    out["occupancy_s"] = _cpu(lambda: occ.append(occupancy_grid(Vn, F2)))
    marks = []
    out["surface_cells_s"] = _cpu(lambda: marks.append(surface_cells(Vn, F2)))
    cells = np.argwhere(occ[0].reshape(marks[0].shape) | marks[0])
    out["volume_s"] = _cpu(lambda: sample_volume(Vn, F2, 4096, shape_rng(0, path.name), cells))
    out["volume_box_s"] = _cpu(lambda: sample_volume(Vn, F2, 4096, shape_rng(0, path.name)))
    return out


def _command(path: Path, out: Path) -> tuple[float, float]:
    env = dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    subprocess.run([sys.executable, "-m", "fine2coarse.cli", "abstract", str(path), "--out", str(out), "--no-progress",
                    "--overwrite"], check=True, env=env, capture_output=True, cwd=ROOT)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def run(quick: bool = False) -> dict:
    import torch

    from fine2coarse.data.io import discover
    from fine2coarse.inputs import mesh_shape

    torch.set_num_threads(1)
    repeats = 1 if quick else 3
    res: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        paths = _meshes(tmp, quick)
        for path in paths:
            name = path.stem
            item = next(iter(discover(path)))
            res[f"{name}_faces"] = len(_faces(path))
            mesh_shape(item, path, volume_points=True)  # untimed: imports
            res[f"{name}_input_cpu_s"] = round(statistics.median(
                _cpu(lambda: mesh_shape(item, path, volume_points=True)) for _ in range(repeats)), 3)
            res.update({f"{name}_{k}": round(v, 3) for k, v in _stages(path).items()})
            wall, cpu = _command(path, tmp / "out")
            res[f"{name}_abstract_wall_s"], res[f"{name}_abstract_cpu_s"] = round(wall, 2), round(cpu, 2)
    return res


def _faces(path: Path):
    from fine2coarse.data.io import load_mesh

    return load_mesh(path).faces


if __name__ == "__main__":
    import json

    print(json.dumps(run(quick="--quick" in sys.argv), indent=1))
