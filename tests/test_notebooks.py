"""Every notebook of the course (and every solution notebook) runs headless, and each .py/.ipynb pair is in sync.

Notebooks are found by globbing notebooks/*.ipynb and notebooks/solutions/*.ipynb, so a notebook added later is
run too. Each runs in a fresh kernel from its own folder with F2C_FAST=1 (the fast mode of its heavy cells), PyVista
off screen with the static backend (real PNGs), and matplotlib's inline backend.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = ROOT / "notebooks"
IPYNBS = sorted(NOTEBOOKS.glob("*.ipynb")) + sorted((NOTEBOOKS / "solutions").glob("*.ipynb"))
SCRIPTS = sorted(NOTEBOOKS.glob("*.py")) + sorted((NOTEBOOKS / "solutions").glob("*.py"))
TIMEOUT_PER_CELL = 600


def _rel(p: Path) -> str:
    return str(p.relative_to(ROOT))


def kernel_env() -> dict[str, str]:
    """The environment of a notebook kernel in the tests (also used by the browser test)."""
    env = dict(os.environ)
    env.pop("MPLBACKEND", None)  # the kernel's inline backend, not the tests' Agg
    env.update(
        F2C_FAST="1",
        PYVISTA_OFF_SCREEN="true",
        PYVISTA_JUPYTER_BACKEND="static",
        VTK_DEFAULT_OPENGL_WINDOW="vtkEGLRenderWindow",
        OMP_NUM_THREADS=env.get("OMP_NUM_THREADS", "1"),
        MKL_NUM_THREADS=env.get("MKL_NUM_THREADS", "1"),
        PYDEVD_DISABLE_FILE_VALIDATION="1",
    )
    return env


def test_course_notebooks_exist():
    names = [p.stem for p in NOTEBOOKS.glob("*.py")]
    assert "00_big_picture" in names and "01_target_functions" in names and "02_cuboids_and_sampling" in names, names
    assert "11_structure" in names and (NOTEBOOKS / "solutions" / "11_structure_solutions.py").is_file(), names


@pytest.mark.slow
@pytest.mark.parametrize("path", IPYNBS, ids=_rel)
def test_notebook_runs(path: Path):
    import nbformat
    from nbclient import NotebookClient
    from nbclient.exceptions import CellExecutionError

    nb = nbformat.read(path, as_version=4)
    client = NotebookClient(
        nb,
        timeout=TIMEOUT_PER_CELL,
        kernel_name="python3",
        resources={"metadata": {"path": str(path.parent)}},
    )
    start = time.perf_counter()
    try:
        client.execute(env=kernel_env())
    except CellExecutionError as e:  # the message holds the failing cell and its traceback
        pytest.fail(f"{_rel(path)} failed:\n{e}", pytrace=False)
    seconds = time.perf_counter() - start
    print(f"{_rel(path)}: {seconds:.1f} s")
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    assert not [o for o in outputs if o.get("output_type") == "error"]
    # Stray tracebacks in stderr (a warning is fine, an exception printed by a callback is not).
    stderr = "".join(o.get("text", "") for o in outputs if o.get("name") == "stderr")
    assert "Traceback" not in stderr, f"{_rel(path)} printed a traceback:\n{stderr[-2000:]}"


@pytest.mark.parametrize("script", SCRIPTS, ids=_rel)
def test_pair_in_sync(script: Path):
    """The percent script and its .ipynb hold the same cells (jupytext), and the .ipynb carries no outputs."""
    import jupytext

    ipynb = script.with_suffix(".ipynb")
    assert ipynb.exists(), f"{_rel(script)} has no paired {ipynb.name}: run `jupytext --to ipynb {_rel(script)}`"
    header = script.read_text().split("# ---", 2)[1] if script.read_text().startswith("# ---") else ""
    assert "formats: ipynb,py:percent" in header, f"{_rel(script)}: header lacks 'formats: ipynb,py:percent'"
    py_nb = jupytext.read(script)
    ipy_nb = jupytext.read(ipynb)

    def cells(nb):
        return [(c.cell_type, c.source.strip(), sorted(c.metadata.get("tags", []))) for c in nb.cells]

    a, b = cells(py_nb), cells(ipy_nb)
    for i, (x, y) in enumerate(zip(a, b)):
        assert x == y, f"{_rel(script)} and {ipynb.name} differ at cell {i}: run `make sync`\n{x}\n---\n{y}"
    assert len(a) == len(b), f"{_rel(script)} has {len(a)} cells, {ipynb.name} {len(b)}: run `make sync`"
    with_outputs = [i for i, c in enumerate(ipy_nb.cells) if c.cell_type == "code" and c.get("outputs")]
    assert not with_outputs, f"{ipynb.name}: commit it without outputs (cells {with_outputs} have some)"


def test_every_ipynb_has_a_script():
    lonely = [_rel(p) for p in IPYNBS if not p.with_suffix(".py").exists()]
    assert not lonely, f"notebooks without a paired percent script: {lonely}"


def test_sync_check_catches_a_difference(tmp_path):
    """The pair check is not vacuous: an edited script no longer matches its notebook."""
    import jupytext

    src = NOTEBOOKS / "01_target_functions.py"
    edited = tmp_path / src.name
    edited.write_text(src.read_text().replace("k_max, k_min = 128, 7", "k_max, k_min = 64, 7"))
    a = [c.source for c in jupytext.read(edited).cells]
    b = [c.source for c in jupytext.read(src.with_suffix(".ipynb")).cells]
    assert a != b
