"""`fine2coarse abstract --format png`: per shape a picture of the input beside its cuboids (mesh | network, and
with --refine mesh | network | refined), one camera and one scale; a clear line without the viz extra."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from fine2coarse.cli import main
from fine2coarse.cuboids import CuboidSet
from fine2coarse.data.export import write_mesh
from fine2coarse.data.generators import generate_shape

SAMPLES = Path(__file__).resolve().parents[1] / "data_samples"
CKPT = str(SAMPLES / "checkpoints" / "chair.pt")
CELL = 360  # vis.abstraction_plotter's default panel size


@pytest.fixture(scope="module")
def chair_mesh(tmp_path_factory):
    """A procedural chair of the bundled generators as a mesh file."""
    path = tmp_path_factory.mktemp("png") / "chair.obj"
    s = generate_shape("chair", 5, 0)
    write_mesh(path, s.vertices, s.faces)
    return path


def panels(path: Path, n: int) -> list[np.ndarray]:
    import imageio.v3 as iio

    img = np.asarray(iio.imread(path))[..., :3].astype(int)
    assert img.shape == (CELL, CELL * n, 3)
    return [img[:, k * CELL:(k + 1) * CELL] for k in range(n)]


def drawn(panel: np.ndarray) -> np.ndarray:
    """Pixels that differ from the background (the top-right corner's colour), below the title."""
    body = panel[40:]
    return np.abs(body - body[0, -1]).sum(-1) > 30


def coloured(panel: np.ndarray) -> float:
    """Share of saturated pixels (cuboid faces; the mesh, its ghost and the background are grey)."""
    body = panel[40:]
    return float(((body.max(-1) - body.min(-1)) > 60).mean())


def rows_spanned(mask: np.ndarray) -> int:
    rows = np.flatnonzero(mask.any(1))
    return int(rows[-1] - rows[0]) if len(rows) else 0


def test_png_of_a_mesh_shows_the_mesh_beside_its_cuboids(chair_mesh, tmp_path, capsys):
    pytest.importorskip("pyvista")
    out = tmp_path / "out"
    assert main(["abstract", str(chair_mesh), "--checkpoint", CKPT, "--out", str(out), "--format", "png",
                 "--no-progress"]) == 0
    assert (out / "chair.json").is_file()
    mesh, network = panels(out / "chair.png", 2)
    # the mesh panel: a solid grey mesh, no cuboid colours; the cuboid panel: coloured faces
    assert drawn(mesh).mean() > 0.05 and coloured(mesh) < 0.001
    assert coloured(network) > 0.03
    # one scale: the chair spans (about) as many rows on the left as its cuboids and ghost on the right
    assert abs(rows_spanned(drawn(mesh)) - rows_spanned(drawn(network))) <= 0.15 * rows_spanned(drawn(mesh))
    # a rerun asking for json alone removes the picture (it would show stale cuboids); asking again draws it
    assert main(["abstract", str(chair_mesh), "--checkpoint", CKPT, "--out", str(out), "--format", "json",
                 "--no-progress", "--seed", "1"]) == 0
    assert not (out / "chair.png").exists()
    assert main(["abstract", str(chair_mesh), "--checkpoint", CKPT, "--out", str(out), "--format", "json,png",
                 "--no-progress", "--seed", "1"]) == 0
    assert (out / "chair.png").is_file()


def test_png_with_refine_shows_mesh_network_and_refined(chair_mesh, tmp_path):
    pytest.importorskip("pyvista")
    out = tmp_path / "out"
    assert main(["abstract", str(chair_mesh), "--checkpoint", CKPT, "--out", str(out), "--format", "json,png",
                 "--refine", "5", "--no-progress"]) == 0
    mesh, network, refined = panels(out / "chair.png", 3)
    assert coloured(mesh) < 0.001 and coloured(network) > 0.03 and coloured(refined) > 0.03
    assert not np.array_equal(network, refined)  # the refined cuboids moved


def test_png_of_a_prepared_shape_draws_its_points(tmp_path):
    pytest.importorskip("pyvista")
    out = tmp_path / "out"
    assert main(["abstract", str(SAMPLES / "real"), "--checkpoint", CKPT, "--out", str(out), "--format", "png",
                 "--split", "test", "--category", "table", "--no-progress"]) == 0
    pngs = sorted(out.rglob("*.png"))
    assert pngs and len(pngs) == len(list(out.rglob("*.json")))
    points, network = panels(pngs[0], 2)
    assert drawn(points).mean() > 0.01 and coloured(network) > 0.03


def test_scene_bounds_hold_the_shape_and_every_cuboid():
    from fine2coarse.vis.abstraction import scene_bounds

    pts = np.array([[0.0, 0.0, 0.0], [0.1, 0.2, 0.3]])
    far = CuboidSet.from_boxes(np.array([[2.0, 0.0, 0.0]]), np.array([[0.5, 0.1, 0.1]]))
    assert np.allclose(scene_bounds(pts, [far]), [0.0, 2.5, -0.1, 0.2, -0.1, 0.3])
    assert np.allclose(scene_bounds(pts, [far.subset([])]), [0.0, 0.1, 0.0, 0.2, 0.0, 0.3])


def test_every_panel_frames_the_shape_and_every_cuboid(chair_mesh, tmp_path):
    """A cuboid far from the shape makes room in every panel, the mesh's too: the panels share one scale."""
    pytest.importorskip("pyvista")
    from fine2coarse.vis import save_png
    from fine2coarse.vis.abstraction import abstraction_plotter

    s = generate_shape("chair", 5, 0)
    V = np.asarray(s.vertices, dtype=float)
    V = (V - V.mean(0)) / np.abs(V - V.mean(0)).max()
    near = CuboidSet.from_boxes(np.array([[0.0, 0.0, 0.0]]), np.array([[0.3, 0.3, 0.3]]))
    far = CuboidSet.from_boxes(np.array([[0.0, 0.0, 0.0], [0.0, 3.0, 0.0]]), np.array([[0.3, 0.3, 0.3]] * 2))
    spans = {}
    for name, cs in (("near", near), ("far", far)):
        pl = abstraction_plotter((V, s.faces), [("network", cs)])
        save_png(pl, tmp_path / f"{name}.png")
        pl.close()
        spans[name] = rows_spanned(drawn(panels(tmp_path / f"{name}.png", 2)[0]))
    assert spans["far"] < 0.7 * spans["near"]


def test_png_without_pyvista_says_to_install_the_viz_extra(chair_mesh, tmp_path, monkeypatch, capsys):
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "pyvista" else real(name, *a))
    out = tmp_path / "out"
    assert main(["abstract", str(chair_mesh), "--checkpoint", CKPT, "--out", str(out), "--format", "json,png"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install 'fine2coarse[viz]'" in err[0] and "--format png" in err[0]
    assert not out.exists()
