"""fine2coarse.vis: the helpers build the right objects, and the sliders really redraw."""

from __future__ import annotations

import io

import numpy as np
import pytest
import torch

from fine2coarse import geometry as G
from fine2coarse import vis
from fine2coarse.cuboids import CuboidSet
from fine2coarse.schedules import count_at_epoch, target_count


def _png_array(png: bytes) -> np.ndarray:
    import imageio.v3 as iio

    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    return np.asarray(iio.imread(io.BytesIO(png)))


def _two_cuboids() -> CuboidSet:
    q = G.normalize_quaternion(torch.tensor([[1.0, 0.2, 0.1, 0.0], [0.9, 0.0, 0.3, 0.2]], dtype=torch.float64)).numpy()
    return CuboidSet(q, [[-0.2, 0, 0], [0.2, 0.05, 0]], [[0.15, 0.1, 0.05], [0.1, 0.2, 0.1]], [1, 0.9], [3, 40])


# -------------------------------------------------------------------------------------------------
def test_plot_schedules_draws_gamma_and_counts():
    fig = vis.plot_schedules(128, 7, 100)
    lines = {ln.get_gid(): ln for ln in fig.axes[0].lines if ln.get_gid()}
    for kind in ("linear", "exp", "cosine", "half-cos"):
        x, y = lines[f"gamma:{kind}"].get_data()
        np.testing.assert_array_equal(x, np.arange(101))
        np.testing.assert_allclose(y, target_count(np.arange(101) / 100, kind, 128, 7))
        _, c = lines[f"count:{kind}"].get_data()
        assert c[37] == count_at_epoch(37, 100, kind, 128, 7)
    img = _png_array(vis.figure_png(fig))
    assert img.shape[0] > 200 and img.std() > 10
    # the figure displays itself in a notebook without pyplot
    assert fig._repr_png_()[:4] == b"\x89PNG"


def test_plot_schedules_kinds_and_callables():
    def steps(phi, kappa_max, kappa_min):
        return np.where(phi < 0.5, kappa_max, kappa_min)

    fig = vis.plot_schedules(32, 4, 10, kinds=["half-cos", steps], integer=False, highlight="half-cos", epoch=5)
    gids = sorted(ln.get_gid() for ln in fig.axes[0].lines if ln.get_gid())
    assert gids == ["gamma:half-cos", "gamma:steps"]
    with pytest.raises(ValueError, match="kappa_min"):
        vis.plot_schedules(4, 32, 10)


def test_schedule_command_plot(tmp_path, capsys):
    from fine2coarse.cli import main

    out = tmp_path / "gamma.png"
    assert main(["schedule", "--epochs", "50", "--plot", str(out)]) == 0
    assert _png_array(out.read_bytes()).std() > 10
    assert "wrote" in capsys.readouterr().out


def test_count_table_html_lists_counts():
    html = vis.count_table_html(128, 7, 1000, "half-cos", rows=11)
    assert html.count("<tr>") == 12
    assert f"<b>{count_at_epoch(500, 1000, 'half-cos', 128, 7)}</b>" in html


# -------------------------------------------------------------------------------------------------
def test_schedule_explorer_redraws_on_every_control():
    ex = vis.schedule_explorer(kappa_max=64, kappa_min=5, epochs=100)
    labels = {c.description for c in ex.controls.values()}
    assert {"κ_max", "κ_min", "kind", "epochs", "epoch"} <= labels
    first = ex.pngs[0]
    seen = {first}
    for name, value in [("kappa_min", 12), ("kind", "linear"), ("epochs", 300), ("kappa_max", 100), ("epoch", 150)]:
        n = ex.redraws
        ex.set(**{name: value})
        assert ex.redraws > n, name
        assert ex.pngs[0] not in seen, f"the picture did not change with {name}"
        seen.add(ex.pngs[0])
    # the text shows the integer count at the marked epoch
    html = ex.result[1]
    assert f"<b>{count_at_epoch(150, 300, 'linear', 100, 12)}</b> cuboids" in html


def test_schedule_explorer_keeps_kappa_min_below_kappa_max():
    ex = vis.schedule_explorer(kappa_max=64, kappa_min=30, epochs=100)
    ex.set(kappa_max=20)
    assert ex.controls["kappa_min"].max == 20 and ex.controls["kappa_min"].value <= 20
    assert ex.error is None
    ex.set(epochs=10)
    assert ex.controls["epoch"].max == 10


def test_slider_panel_generic_and_errors():
    calls = []

    def render(a, b):
        calls.append((a, b))
        if a > 5:
            raise ValueError("a too large")
        fig = vis.new_figure((2, 2))
        fig.add_subplot().plot([0, 1], [0, a * b])
        return fig, f"<p>{a}·{b}</p>"

    panel = vis.slider_panel(render, a=vis.int_slider("a", 0, 10, 1), b=vis.float_slider("b", 0, 1, 0.5))
    assert calls == [(1, 0.5)] and len(panel.pngs) == 1
    before = panel.pngs[0]
    panel.set(a=3)
    assert calls[-1] == (3, 0.5) and panel.pngs[0] != before
    panel.set(a=7)  # a ValueError becomes a message, not a traceback
    assert panel.error == "a too large" and panel.pngs == []
    with pytest.raises(KeyError, match="controls are"):
        panel.set(c=1)


# -------------------------------------------------------------------------------------------------
def test_cuboid_plotter_from_cuboid_set_and_tensors():
    cs = _two_cuboids()
    pl = vis.cuboid_plotter(cs, points=np.random.rand(50, 3) - 0.5, labels=True, off_screen=True)
    datasets = (getattr(getattr(a, "mapper", None), "dataset", None) for a in pl.renderer.actors.values())
    meshes = [d for d in datasets if d is not None]
    cub = next(m for m in meshes if "index" in m.cell_data)
    assert cub.n_cells == 24
    np.testing.assert_array_equal(np.unique(cub.cell_data["index"]), [3, 40])
    np.testing.assert_array_equal(cub.cell_data["rgba"][0], G.index_colors(3))
    assert any(m.n_points == 50 for m in meshes)
    pl.close()
    # the same from batched tensors (1, M, .) with an index
    r, t, s = cs.tensors()
    pl2 = vis.cuboid_plotter((r, t, s, torch.tensor([3, 40])), off_screen=True)
    pl2.close()
    with pytest.raises(ValueError, match="batch size 1"):
        vis.cuboid_plotter((r.repeat(2, 1, 1), t.repeat(2, 1, 1), s.repeat(2, 1, 1)), off_screen=True)


def test_plotter_png_renders_cuboids_in_their_index_colours(tmp_path):
    cs = _two_cuboids()
    pl = vis.cuboid_plotter(cs, window_size=(320, 240), off_screen=True, show_edges=False)
    img = _png_array(vis.plotter_png(pl))
    assert img.shape[:2] == (240, 320)
    rgb = img[..., :3].reshape(-1, 3).astype(int)
    background = np.median(rgb[:50], axis=0)
    assert (np.abs(rgb - background).sum(1) > 30).mean() > 0.05  # something was drawn
    # shaded faces keep the hue of the index colour: some pixels are close to each cuboid's colour direction
    for i in cs.index:
        c = G.index_colors(i)[:3].astype(float)
        cos = rgb @ c / (np.linalg.norm(rgb, axis=1) * np.linalg.norm(c) + 1e-9)
        assert (cos > 0.995).sum() > 50, i
    path = vis.save_png(pl, tmp_path / "pics" / "cuboids.png")
    assert _png_array(open(path, "rb").read()).shape == img.shape
    pl.close()


def test_slider_panel_with_a_plotter():
    cs = _two_cuboids()

    def render(scale):
        moved = CuboidSet(cs.rotation, cs.translation, cs.half_size * scale, cs.existence, cs.index)
        return vis.cuboid_plotter(moved, window_size=(200, 150), off_screen=True)

    panel = vis.slider_panel(render, scale=vis.float_slider("scale", 0.5, 2.0, 1.0))
    before = panel.pngs[0]
    panel.set(scale=1.8)
    assert panel.pngs[0] != before and _png_array(panel.pngs[0]).shape[:2] == (150, 200)


def test_live_scene_replaces_the_actors_and_keeps_the_camera():
    """Static backend (the tests): one plotter for the scene's life, actors replaced on every change, the camera
    the learner left kept, the picture and the HTML updated."""
    cs = _two_cuboids()

    def draw(pl, scale):
        moved = CuboidSet(cs.rotation, cs.translation, cs.half_size * scale, cs.existence, cs.index)
        vis.cuboid_plotter(moved, plotter=pl)  # sets the y-up camera, as every picture does
        return f"<p>scale {scale:.2f}</p>"

    scene = vis.live_scene(draw, scale=vis.float_slider("scale", 0.5, 2.0, 1.0), window_size=(200, 150))
    assert not scene.live and scene.viewer is None and scene.text == "<p>scale 1.00</p>"
    plotter, actors = scene.plotter, len(scene.plotter.renderer.actors)
    before = scene.pngs[0]
    assert _png_array(before).shape[:2] == (150, 200) and scene.image.value == before
    scene.plotter.camera_position = [(0.0, 0.0, 3.0), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0)]  # the learner turns the view
    turned = scene.plotter.camera_position.to_list()
    scene.set(scale=1.8)
    assert scene.plotter is plotter and len(plotter.renderer.actors) == actors, "the actors are replaced, not added"
    assert np.allclose(scene.plotter.camera_position.to_list(), turned), "the turned camera stays"
    assert scene.pngs[0] != before and scene.image.value == scene.pngs[0] and scene.html.value == "<p>scale 1.80</p>"
    assert scene.redraws == 2 and scene.snapshot()[:4] == b"\x89PNG"
    with pytest.raises(KeyError, match="scale"):
        scene.set(size=1.0)


def test_live_scene_under_a_live_backend_pushes_every_redraw_to_its_view(monkeypatch):
    """Under trame the scene shows the plotter's viewer widget (no PNGs) and every change ends in the viewer's
    update(); the browser test checks the same in a real JupyterLab."""
    import ipywidgets as w
    import pyvista as pv

    from fine2coarse.vis import sliders

    updates, shown = [], []

    class Viewer:
        def update(self):
            updates.append(1)

    def show(self, jupyter_backend=None, return_viewer=False, **kw):  # Plotter.show under trame: a widget
        shown.append((jupyter_backend, return_viewer))
        widget = w.HTML("<iframe></iframe>")
        widget.viewer = Viewer()
        return widget

    monkeypatch.setattr(sliders, "live_backend", lambda: "trame")
    monkeypatch.setattr(pv, "set_jupyter_backend", lambda backend: None)
    monkeypatch.setattr(pv.Plotter, "show", show)
    cs = _two_cuboids()

    def draw(pl, scale):
        vis.cuboid_plotter(CuboidSet(cs.rotation, cs.translation, cs.half_size * scale, cs.existence, cs.index),
                           plotter=pl)

    scene = vis.live_scene(draw, scale=vis.float_slider("scale", 0.5, 2.0, 1.0), window_size=(200, 150))
    assert scene.live and shown == [("trame", True)] and scene.view.children == (scene.viewer,)
    assert scene.pngs == [] and updates == []
    scene.set(scale=1.5)
    scene.set(scale=0.7)
    assert updates == [1, 1] and scene.pngs == [] and scene.redraws == 3
    assert vis.live_scene(draw, scale=vis.float_slider("scale", 0.5, 2.0, 1.0), live=False).pngs, "live=False: PNGs"
    scene.plotter.close()


def test_methods_plotter_draws_into_a_given_plotter():
    from fine2coarse import course
    from fine2coarse.baselines import single_box
    from fine2coarse.data.dataset import PreparedDataset

    ds = PreparedDataset(course.shapes_dir())
    shape = ds.load(ds.records(split="test", category="chair")[0])
    sets = {"single_box": single_box(shape), "two": _two_cuboids()}
    pl = vis.new_plotter((1, 2), (300, 150), off_screen=True)
    assert vis.methods_plotter(sets, shape, plotter=pl) is pl
    assert all(len(r.actors) >= 3 for r in pl.renderers)  # faces, edges, points (and the title) in each column
    with pytest.raises(ValueError, match=r"expected \(1, 3\)"):
        vis.methods_plotter({**sets, "three": _two_cuboids()}, shape, plotter=pl)
    pl.close()


def test_to_png_rejects_other_objects():
    with pytest.raises(TypeError, match="Figure"):
        vis.to_png(42)


# -------------------------------------------------------------------------------------------------
# The one camera and style
def _view_direction(pl) -> np.ndarray:
    pos, focal, _ = pl.camera_position
    d = np.subtract(pos, focal)
    return d / np.linalg.norm(d)


def test_every_picture_looks_through_the_one_y_up_camera():
    pytest.importorskip("pyvista")
    from fine2coarse.data.views import points_plotter
    from fine2coarse.downstream import pictures
    from fine2coarse.vis import Y_UP_CAMERA

    want = np.subtract(Y_UP_CAMERA[0], Y_UP_CAMERA[1])
    want = want / np.linalg.norm(want)
    cs = _two_cuboids()
    xyz = np.random.default_rng(0).uniform(-0.3, 0.3, (50, 3))
    plotters = {
        "cuboid_plotter": vis.cuboid_plotter(cs, points=xyz, off_screen=True),
        "points_plotter": points_plotter(xyz, off_screen=True),
        "segmentation_view": pictures.segmentation_view(xyz, np.arange(50) % 3, off_screen=True),
        "cluster_grid": pictures.cluster_grid([cs, cs], [0, 1], per_cluster=1, off_screen=True),
    }
    for name, pl in plotters.items():
        np.testing.assert_allclose(pl.camera.up, (0.0, 1.0, 0.0), atol=1e-9, err_msg=name)
        np.testing.assert_allclose(_view_direction(pl), want, atol=1e-6, err_msg=name)
        pl.close()


def test_the_z_up_camera_is_the_y_up_camera_turned_with_the_shape():
    from fine2coarse.data.normalize import up_rotation
    from fine2coarse.vis import Y_UP_CAMERA, Z_UP_CAMERA, camera_for

    # R_up of a z-up input (the rotation `prepare --up z` applies) takes the z-up camera onto the y-up one.
    for zc, yc in zip(Z_UP_CAMERA, Y_UP_CAMERA):
        np.testing.assert_allclose(up_rotation("z") @ np.asarray(zc), yc, atol=1e-12)
    assert camera_for("y") is Y_UP_CAMERA
    with pytest.raises(ValueError, match="expected 'y' or 'z'"):
        camera_for("x")


def test_vis_imports_without_drawing_libraries_and_is_the_one_drawing_module():
    import importlib.util
    import subprocess
    import sys

    assert importlib.util.find_spec("fine2coarse.viz") is None, "one drawing module: fine2coarse.vis"
    code = ("import sys; import fine2coarse, fine2coarse.vis; "
            "print(sorted(m for m in ('pyvista', 'matplotlib', 'ipywidgets', 'imageio') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]", out
