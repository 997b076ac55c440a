"""The course as a learner uses it: JupyterLab in a real headless Chromium.

The suite starts JupyterLab on 127.0.0.1 (a token, a free port) over a temporary copy of notebooks/, drives Debian's
Chromium through Playwright, opens a notebook, runs all cells, moves a slider and checks that the picture in the
slider panel changed. A second JupyterLab runs its kernels with PyVista's trame backend (as `make lab` does) and
checks that live 3D views follow their sliders (04's cuboid, 07's θ_merge re-merging inside the view) and turn when
the mouse drags them: the view's pixels before and after differ. Screenshots go to the test's temporary folder and
to outputs/browser/.

Run alone with `pytest -m browser tests/test_browser.py`. Needs `/usr/bin/chromium` (`apt-get install chromium`;
`.ci/run` installs it) and the Python package `playwright` (its own browser download is not used).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest
from test_notebooks import kernel_env  # the same kernel environment as the headless notebook runs

pytestmark = [pytest.mark.browser, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = os.environ.get("F2C_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_FLAGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-dev-shm-usage",
]
SERVER_START_S = 90
KERNEL_IDLE_S = 120
RUN_ALL_S = 420
REDRAW_S = 90
SHOTS = ROOT / "outputs" / "browser"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _course_copy(dst: Path) -> Path:
    """notebooks/ copied (JupyterLab may write into it), every other top-level folder linked (data_samples, ...)."""
    dst.mkdir()
    shutil.copytree(ROOT / "notebooks", dst / "notebooks", ignore=shutil.ignore_patterns(".ipynb_checkpoints"))
    for entry in ROOT.iterdir():
        if entry.name not in ("notebooks", ".git", ".venv") and not entry.name.startswith("."):
            (dst / entry.name).symlink_to(entry)
    return dst


def _lab_settings(dst: Path) -> Path:
    """User settings: no autosave, no news or update checks."""
    for plugin, values in {
        "@jupyterlab/docmanager-extension/plugin": {"autosave": False},
        "@jupyterlab/apputils-extension/notification": {"fetchNews": "false", "checkForUpdates": False},
    }.items():
        path = dst / (plugin + ".jupyterlab-settings")
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(values))
    return dst


class Lab:
    """A JupyterLab server in its own process group; `stop()` shuts it and its kernels down."""

    def __init__(self, root: Path, work: Path, env_overrides: dict | None = None):
        self.port = _free_port()
        self.token = os.urandom(12).hex()
        self.url = f"http://127.0.0.1:{self.port}"
        self.log_path = work / "jupyterlab.log"
        env = kernel_env()
        env.update(env_overrides or {})
        env["JUPYTER_RUNTIME_DIR"] = str(work / "runtime")
        cmd = [
            str(Path(sys.executable).with_name("jupyter")), "lab", "--no-browser",
            "--ServerApp.ip=127.0.0.1", f"--ServerApp.port={self.port}", "--ServerApp.port_retries=0",
            f"--IdentityProvider.token={self.token}", f"--ServerApp.root_dir={root}",
            "--LabApp.expose_app_in_browser=True",
            f"--LabApp.user_settings_dir={_lab_settings(work / 'settings')}",
            f"--LabApp.workspaces_dir={work / 'workspaces'}",
        ]
        if os.geteuid() == 0:  # CI containers run as root
            cmd.append("--ServerApp.allow_root=True")
        self._log = open(self.log_path, "w")
        self.proc = subprocess.Popen(cmd, cwd=root, env=env, stdout=self._log, stderr=subprocess.STDOUT,
                                     start_new_session=True)
        deadline = time.monotonic() + SERVER_START_S
        while True:
            if self.proc.poll() is not None:
                raise RuntimeError(f"JupyterLab exited with {self.proc.returncode}:\n{self.log()}")
            try:
                with urllib.request.urlopen(f"{self.url}/api/status?token={self.token}", timeout=2) as r:
                    if r.status == 200:
                        break
            except OSError:
                pass
            if time.monotonic() > deadline:
                self.stop()
                raise RuntimeError(f"JupyterLab did not answer within {SERVER_START_S} s:\n{self.log()}")
            time.sleep(0.5)

    def log(self) -> str:
        self._log.flush()
        return self.log_path.read_text()[-4000:]

    def stop(self) -> None:
        if self.proc.poll() is None:
            try:  # the clean way: the server shuts its kernels down and exits
                req = urllib.request.Request(f"{self.url}/api/shutdown?token={self.token}", method="POST")
                urllib.request.urlopen(req, timeout=5).close()
                self.proc.wait(timeout=20)
            except (OSError, subprocess.TimeoutExpired):
                pass
        try:  # whatever is left of the process group (the server, kernels)
            os.killpg(self.proc.pid, signal.SIGTERM)
            time.sleep(1)
            os.killpg(self.proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        if self.proc.poll() is None:
            self.proc.wait(timeout=10)
        self._log.close()


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    if not Path(CHROMIUM).exists():
        pytest.skip(f"{CHROMIUM} not found: install Debian's chromium (apt-get install chromium)")
    pytest.importorskip("playwright.sync_api", reason="the playwright Python package is not installed")
    work = tmp_path_factory.mktemp("lab")
    server = Lab(_course_copy(work / "course"), work)
    try:
        yield server
    finally:
        server.stop()


@pytest.fixture(scope="module")
def browser_context(lab, tmp_path_factory):
    from playwright.sync_api import sync_playwright

    profile = tmp_path_factory.mktemp("chromium-profile")
    with sync_playwright() as p:
        context = p.chromium.launch_persistent_context(
            str(profile), executable_path=CHROMIUM, headless=True, args=CHROMIUM_FLAGS,
            viewport={"width": 1400, "height": 1000},
        )
        try:
            yield context
        finally:
            context.close()


# -------------------------------------------------------------------------------------------------
# JupyterLab, driven through its public command registry (window.jupyterapp) and the page itself.
_NOTEBOOK_STATE = """() => {
  const w = window.jupyterapp && window.jupyterapp.shell.currentWidget;
  if (!w || !w.content || !w.content.widgets || !w.sessionContext) return null;
  const kernel = w.sessionContext.session && w.sessionContext.session.kernel;
  const cells = w.content.widgets.filter(c => c.model.type === 'code');
  const errors = [];
  for (const c of w.content.widgets) {
    if (c.model.type !== 'code') continue;
    for (const o of c.model.outputs.toJSON()) {
      if (o.output_type === 'error') errors.push(o.ename + ': ' + o.evalue);
    }
  }
  return {
    path: w.context ? w.context.path : null,
    kernel: kernel ? kernel.status : null,
    status: w.sessionContext.kernelDisplayStatus,
    cells: cells.length,
    executed: cells.filter(c => c.model.executionCount !== null).length,
    running: Array.from(w.node.querySelectorAll('.jp-InputPrompt')).some(p => p.textContent.includes('*')),
    errors: errors,
  };
}"""


def _wait(page, predicate, timeout_s: float, what: str, poll_s: float = 1.0):
    deadline = time.monotonic() + timeout_s
    last = None
    while time.monotonic() < deadline:
        last = predicate()
        if last:
            return last
        page.wait_for_timeout(poll_s * 1000)
    raise AssertionError(f"timed out after {timeout_s:.0f} s waiting for {what} (last state: {last})")


def _state(page):
    return page.evaluate(_NOTEBOOK_STATE)


def _open_and_run(page, lab: Lab, relpath: str) -> dict:
    page.goto(f"{lab.url}/lab/tree/{relpath}?token={lab.token}", wait_until="domcontentloaded", timeout=120_000)
    page.wait_for_function("() => window.jupyterapp && window.jupyterapp.shell.currentWidget", timeout=120_000)
    # The notebook must be the current widget (a tab opened earlier may still be current for a moment).
    name = Path(relpath).name
    _wait(page, lambda: (s := _state(page)) and (s["path"] or "").endswith(name) and s["kernel"] == "idle"
          and s["cells"] > 0 and s, KERNEL_IDLE_S, f"the kernel of {relpath} to start")
    def done():
        s = _state(page)
        return s and s["kernel"] == "idle" and not s["running"] and s["executed"] == s["cells"] and s

    started = lambda: (s := _state(page)) and (s["running"] or s["executed"] > 0 or s["kernel"] == "busy") and s  # noqa: E731
    for attempt in range(3):  # run-all can be lost while the notebook panel is still settling: ask again
        page.evaluate("() => { window.jupyterapp.commands.execute('notebook:run-all-cells'); }")
        try:
            _wait(page, started, 30, f"the cells of {relpath} to start running")
            break
        except AssertionError:
            if attempt == 2:
                raise
    # Wait for every code cell to have run and the kernel to be idle again (twice in a row: no cell left queued).
    _wait(page, done, RUN_ALL_S, f"all cells of {relpath} to run")
    page.wait_for_timeout(1500)
    state = _wait(page, done, RUN_ALL_S, f"all cells of {relpath} to run")
    assert not state["errors"], f"{relpath}: cells raised {state['errors']}"
    return state


def _slider(page, label: str):
    """The ipywidgets slider whose description is `label` (exactly)."""
    slider = page.locator(".widget-slider").filter(has=page.locator(".widget-label", has_text=label))
    slider = slider.filter(has=page.get_by_text(label, exact=True))
    _wait(page, lambda: slider.count() > 0, 60, f"a slider labelled {label!r}")
    return slider.first


def _panel_image(slider):
    """The image in the slider panel that holds `slider`: the first output image after the slider."""
    return slider.locator("xpath=following::div[contains(@class,'widget-output')]//img").first


def _readout(slider) -> str:
    return slider.locator(".widget-readout").first.inner_text().strip()


def _move_slider(page, slider, steps: int = 3, share: float = 0.15, left: bool = False) -> None:
    """Move the handle like a user: drag it by `share` of the track to the right (or left); fall back to `steps`
    arrow keys if it did not move."""
    slider.scroll_into_view_if_needed()
    handle = slider.locator(".noUi-handle").first
    before = _readout(slider)
    box = handle.bounding_box()
    track = slider.locator(".noUi-target").first.bounding_box()
    x0, y0 = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    shift = max(30.0, share * track["width"])
    x1 = max(x0 - shift, track["x"] + 2) if left else min(x0 + shift, track["x"] + track["width"] - 2)
    if abs(x1 - x0) < 10:  # the handle sits at that end: move the other way
        x1 = x0 + shift if left else x0 - shift
    page.mouse.move(x0, y0)
    page.mouse.down()
    page.mouse.move(x1, y0, steps=8)
    page.mouse.up()
    page.wait_for_timeout(500)
    if _readout(slider) == before:
        handle.focus()
        for _ in range(steps):
            page.keyboard.press("ArrowLeft" if left else "ArrowRight")
        page.wait_for_timeout(500)
    assert _readout(slider) != before, f"the slider did not move (readout stayed {before!r})"


def _wait_image_change(page, image, before: str, what: str) -> str:
    def changed():
        src = image.get_attribute("src") if image.count() else None
        return src if src and src != before else None

    return _wait(page, changed, REDRAW_S, what, poll_s=0.5)


def _screenshot(page, tmp_path: Path, name: str) -> Path:
    path = tmp_path / name
    page.screenshot(path=str(path), full_page=False)
    try:
        SHOTS.mkdir(parents=True, exist_ok=True)
        shutil.copy(path, SHOTS / name)
    except OSError:
        pass
    return path


def _slider_changes_picture(context, lab, tmp_path, relpath: str, label: str, shot: str) -> dict:
    page = context.new_page()
    try:
        start = time.perf_counter()
        _open_and_run(page, lab, relpath)
        ran = time.perf_counter() - start
        slider = _slider(page, label)
        slider.scroll_into_view_if_needed()
        image = _panel_image(slider)
        _wait(page, lambda: image.count() > 0 and image.get_attribute("src"), REDRAW_S, f"the picture under {label!r}")
        before_src, before_value = image.get_attribute("src"), _readout(slider)
        _screenshot(page, tmp_path, shot.replace(".png", "_before.png"))
        _move_slider(page, slider)
        after_src = _wait_image_change(page, image, before_src, f"the picture to change after moving {label!r}")
        image.scroll_into_view_if_needed()
        path = _screenshot(page, tmp_path, shot)
        assert path.stat().st_size > 10_000
        return {"page": page, "before": before_src, "after": after_src, "value": (before_value, _readout(slider)),
                "run_all_s": ran}
    except BaseException:
        _screenshot(page, tmp_path, shot.replace(".png", "_failed.png"))
        page.close()
        raise


def test_target_function_sliders_redraw(browser_context, lab, tmp_path):
    r = _slider_changes_picture(browser_context, lab, tmp_path, "notebooks/01_target_functions.ipynb", "κ_min",
                                "01_target_functions.png")
    page = r["page"]
    try:
        assert r["before"].startswith("data:image/png") or r["before"].startswith("blob:")
        print(f"01: run all {r['run_all_s']:.1f} s, κ_min {r['value'][0]} -> {r['value'][1]}")
        # The kind dropdown redraws too.
        kind = page.locator(".widget-dropdown").filter(has=page.get_by_text("kind", exact=True)).first
        image = _panel_image(_slider(page, "κ_min"))
        before = image.get_attribute("src")
        kind.locator("select").select_option("linear")
        _wait_image_change(page, image, before, "the picture to change after choosing kind = linear")
        text = page.locator(".widget-output").first.inner_text()
        assert "linear" in text and "cuboids" in text
        _screenshot(page, tmp_path, "01_target_functions_linear.png")
    finally:
        page.close()


MERGING = ROOT / "notebooks" / "07_merging.ipynb"
MERGE_LABEL = "θ_merge"


@pytest.mark.skipif(not MERGING.exists(), reason="notebooks/07_merging.ipynb is not part of the course yet")
def test_merging_threshold_slider_redraws(browser_context, lab, tmp_path):
    if MERGE_LABEL not in MERGING.read_text():
        pytest.fail(f"{MERGING.name} has no slider described {MERGE_LABEL!r} (the label this test drives)")
    r = _slider_changes_picture(browser_context, lab, tmp_path, "notebooks/07_merging.ipynb", MERGE_LABEL,
                                "07_merging.png")
    print(f"07: run all {r['run_all_s']:.1f} s, {MERGE_LABEL} {r['value'][0]} -> {r['value'][1]}")
    r["page"].close()


LIVE_LABEL = "live cuboid height"


@pytest.fixture(scope="module")
def live_lab(tmp_path_factory):
    """JupyterLab whose kernels use PyVista's trame backend (what `make lab` sets): live 3D views."""
    if not Path(CHROMIUM).exists():
        pytest.skip(f"{CHROMIUM} not found: install Debian's chromium (apt-get install chromium)")
    pytest.importorskip("trame_pyvista", reason="PyVista's trame backend (pyvista[jupyter]) is not installed")
    work = tmp_path_factory.mktemp("live_lab")
    server = Lab(_course_copy(work / "course"), work, {"PYVISTA_JUPYTER_BACKEND": "trame"})
    try:
        yield server
    finally:
        server.stop()


def test_live_3d_view_follows_a_slider(browser_context, live_lab, tmp_path):
    """Notebook 04 under the trame backend: the 3D view is a live page served by the kernel, and moving the slider
    moves the cuboid in it (the view's pixels change)."""
    page = browser_context.new_page()
    try:
        _open_and_run(page, live_lab, "notebooks/04_loss_terms.ipynb")
        slider = _slider(page, LIVE_LABEL)
        slider.scroll_into_view_if_needed()
        frame = slider.locator("xpath=following::iframe").first
        _wait(page, lambda: frame.count() > 0, REDRAW_S, "the live view's iframe")
        frame.scroll_into_view_if_needed()
        page.wait_for_timeout(5000)  # the trame page loads and draws its first image

        def settled():  # the same pixels twice in a row: the view is drawn and still (not still loading)
            a = frame.screenshot()
            page.wait_for_timeout(2000)
            return a if frame.screenshot() == a else None

        before = _wait(page, settled, REDRAW_S, "the live view to settle", poll_s=0.5)
        (tmp_path / "04_live_before.png").write_bytes(before)
        _screenshot(page, tmp_path, "04_live_before_page.png")
        _move_slider(page, slider)

        def changed():
            shot = frame.screenshot()
            return shot if shot != before else None

        after = _wait(page, changed, REDRAW_S, "the live 3D view to change after moving the slider", poll_s=1.0)
        (tmp_path / "04_live_after.png").write_bytes(after)
        _screenshot(page, tmp_path, "04_live_after_page.png")
        assert len(before) > 5_000 and len(after) > 5_000, "the live view shows a picture, not an empty frame"
    except BaseException:
        _screenshot(page, tmp_path, "04_live_failed.png")
        raise
    finally:
        page.close()


# -------------------------------------------------------------------------------------------------
# Notebook 07 under the trame backend: its θ_merge scene is one live view (vis.live_scene).
def _settled(page, frame, what: str, region=None) -> bytes:
    """The frame's pixels once they are the same twice in a row (drawn and still, not loading or moving)."""
    def shot():
        return page.screenshot(clip=region) if region else frame.screenshot()

    def same_twice():
        a = shot()
        page.wait_for_timeout(1500)
        return a if shot() == a else None

    return _wait(page, same_twice, REDRAW_S, what, poll_s=0.5)


def _keep(tmp_path: Path, name: str, png: bytes) -> None:
    """A frame's screenshot into the test's folder and outputs/browser/."""
    (tmp_path / name).write_bytes(png)
    try:
        SHOTS.mkdir(parents=True, exist_ok=True)
        (SHOTS / name).write_bytes(png)
    except OSError:
        pass


def _drawn_share(png: bytes) -> float:
    """The share of pixels that differ from the background (the most common colour): 0 for an empty view."""
    import io

    import imageio.v3 as iio
    import numpy as np

    rgb = np.asarray(iio.imread(io.BytesIO(png)))[..., :3].reshape(-1, 3).astype(int)
    colours, counts = np.unique(rgb, axis=0, return_counts=True)
    background = colours[np.argmax(counts)]
    return float((np.abs(rgb - background).sum(1) > 40).mean())


def _live_frame(page, label: str):
    """The live view's iframe after the slider labelled `label`, scrolled into view."""
    slider = _slider(page, label)
    slider.scroll_into_view_if_needed()
    frame = slider.locator("xpath=following::iframe").first
    _wait(page, lambda: frame.count() > 0, REDRAW_S, f"the live view after {label!r}")
    frame.scroll_into_view_if_needed()
    return slider, frame


@pytest.fixture(scope="module")
def live_merging(browser_context, live_lab, tmp_path_factory):
    """Notebook 07 run in the trame JupyterLab; one page for the tests below."""
    page = browser_context.new_page()
    try:
        _open_and_run(page, live_lab, "notebooks/07_merging.ipynb")
        yield page
    except BaseException:
        _screenshot(page, tmp_path_factory.mktemp("live_merging"), "07_live_failed.png")
        raise
    finally:
        page.close()


def test_live_view_follows_the_merge_slider(live_merging, tmp_path):
    """Dragging θ_merge below the plane's largest pair ratio re-merges inside the live view: its pixels change and
    the numbers under it count a merge."""
    page = live_merging
    slider, frame = _live_frame(page, MERGE_LABEL)
    numbers = frame.locator("xpath=following::*[contains(., 'merges done')]").last
    _wait(page, lambda: numbers.count() > 0, REDRAW_S, "the numbers under the live view")
    assert "merges done: 0" in numbers.inner_text(), numbers.inner_text()
    page.wait_for_timeout(3000)  # the trame page loads and draws its first image
    before = _settled(page, frame, "the live view to settle")
    _keep(tmp_path, "07_live_before.png", before)
    _move_slider(page, slider, steps=15, share=0.35, left=True)  # θ_merge 1.2 -> about 0.9: below every ratio > 1
    assert float(_readout(slider)) <= 1.0, _readout(slider)

    def changed():
        shot = frame.screenshot()
        return shot if shot != before else None

    after = _wait(page, changed, REDRAW_S, "the live view to change after moving θ_merge")
    _wait(page, lambda: "merges done: 0" not in numbers.inner_text(), REDRAW_S, "the numbers to count a merge")
    _keep(tmp_path, "07_live_after.png", after)
    _screenshot(page, tmp_path, "07_live_after_page.png")
    assert _drawn_share(before) > 0.02 and _drawn_share(after) > 0.02, "the live view shows cuboids, not an empty frame"


def test_live_view_turns_when_the_mouse_drags_it(live_merging, tmp_path):
    """A mouse drag over the live view turns the camera: the view (below its toolbar) shows other pixels, and keeps
    them after the mouse has left (a rotation, not a hover effect)."""
    page = live_merging
    _, frame = _live_frame(page, MERGE_LABEL)
    box = frame.bounding_box()
    below_toolbar = {"x": box["x"], "y": box["y"] + 0.3 * box["height"], "width": box["width"],
                     "height": 0.7 * box["height"]}
    page.mouse.move(box["x"] + box["width"] + 40, box["y"] + box["height"] + 40)  # away from the view
    before = _settled(page, frame, "the live view to settle", below_toolbar)
    _keep(tmp_path, "07_turn_before.png", before)
    x, y = box["x"] + 0.25 * box["width"], box["y"] + 0.6 * box["height"]
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + 0.2 * box["width"], y - 0.1 * box["height"], steps=12)
    page.mouse.up()
    page.mouse.move(box["x"] + box["width"] + 40, box["y"] + box["height"] + 40)
    after = _settled(page, frame, "the turned view to settle", below_toolbar)
    _keep(tmp_path, "07_turn_after.png", after)
    _screenshot(page, tmp_path, "07_turned_page.png")
    assert _drawn_share(before) > 0.02, "the live view shows cuboids before the drag"
    assert after != before, "the live view did not turn when the mouse dragged it"
