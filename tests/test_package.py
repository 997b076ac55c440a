"""The package as installed: dependencies in one place, a light `import fine2coarse`, the command line."""

from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import tomllib
import yaml

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "fine2coarse"
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
BIN = Path(sys.executable).parent

# Import name -> distribution name, for the core dependencies.
IMPORT_TO_DIST = {"torch": "torch", "numpy": "numpy", "scipy": "scipy", "trimesh": "trimesh",
                  "manifold3d": "manifold3d", "igl": "libigl", "sklearn": "scikit-learn", "tqdm": "tqdm",
                  "yaml": "pyyaml"}
# Optional packages that `import fine2coarse` (and every module of it) must not need.
OPTIONAL = ["pyvista", "matplotlib", "ipywidgets", "IPython", "vtk", "vtkmodules", "imageio", "trame",
            "jupyterlab", "jupytext", "nbclient", "playwright", "embreex", "rtree", "ipykernel"]


def _dist_name(requirement: str) -> str:
    return re.split(r"[<>=!~;\[ ]", requirement, maxsplit=1)[0].strip().lower()


def _run(cmd, **kw):
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=env, cwd=kw.pop("cwd", ROOT), **kw)


# -------------------------------------------------------------------------------------------------
def test_environment_yml_defers_to_pyproject():
    env = yaml.safe_load((ROOT / "environment.yml").read_text())
    assert env["name"] == PYPROJECT["project"]["name"]
    conda = [d for d in env["dependencies"] if isinstance(d, str)]
    pips = [d for d in env["dependencies"] if isinstance(d, dict)]
    # conda provides only Python and pip; every other dependency comes from pyproject.toml through pip
    assert sorted(_dist_name(d) for d in conda) == ["pip", "python"], conda
    assert len(pips) == 1 and list(pips[0]) == ["pip"]
    pip = [p.replace(" ", "") for p in pips[0]["pip"]]
    assert pip == ["-e.[dev]"], pip
    # the conda Python satisfies requires-python
    py = next(d for d in conda if d.startswith("python"))
    version = tuple(int(x) for x in re.findall(r"\d+", py)[:2])
    minimum = tuple(int(x) for x in re.findall(r"\d+", PYPROJECT["project"]["requires-python"])[:2])
    assert version >= minimum, (py, PYPROJECT["project"]["requires-python"])


def test_extras_are_consistent():
    extras = PYPROJECT["project"]["optional-dependencies"]
    assert {"viz", "notebooks", "dev"} <= set(extras)
    for name, reqs in extras.items():
        for r in reqs:
            m = re.match(r"fine2coarse\[(.+)\]", r)
            if m:  # an extra that includes other extras names only extras that exist
                assert set(m.group(1).split(",")) <= set(extras), (name, r)
    everything = {_dist_name(r) for reqs in extras.values() for r in reqs}
    for needed in ("pyvista", "matplotlib", "ipywidgets", "jupyterlab", "jupytext", "pytest", "nbclient", "playwright"):
        assert needed in everything, needed
    core = {_dist_name(r) for r in PYPROJECT["project"]["dependencies"]}
    assert not core & {"pyvista", "matplotlib", "ipywidgets", "jupyterlab"}, "viewers and widgets must stay optional"
    # torch stays a range (the README: install the build you want first)
    torch_req = next(r for r in PYPROJECT["project"]["dependencies"] if _dist_name(r) == "torch")
    assert "==" not in torch_req


def _module_level_imports(path: Path) -> set[str]:
    """Top-level package names imported when the module is imported (not inside functions, not in
    try/except ImportError, not under `if TYPE_CHECKING`)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    names: set[str] = set()

    def visit(body):
        for node in body:
            if isinstance(node, ast.Import):
                names.update(a.name.split(".")[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split(".")[0])
            elif isinstance(node, ast.Try):
                guarded = any(
                    isinstance(h.type, ast.Name) and h.type.id in ("ImportError", "ModuleNotFoundError")
                    or isinstance(h.type, ast.Tuple) for h in node.handlers
                )
                if not guarded:
                    visit(node.body)
                visit(node.finalbody)
            elif isinstance(node, ast.If):
                if not (isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING"):
                    visit(node.body)
                    visit(node.orelse)
            elif isinstance(node, (ast.With,)):
                visit(node.body)

    visit(tree.body)
    return names


def test_module_level_imports_are_core_dependencies():
    core = {_dist_name(r) for r in PYPROJECT["project"]["dependencies"]}
    stdlib = set(sys.stdlib_module_names) | {"__future__"}
    problems = []
    for path in sorted(PACKAGE.rglob("*.py")):
        for name in _module_level_imports(path):
            if name in stdlib or name == "fine2coarse":
                continue
            dist = IMPORT_TO_DIST.get(name)
            if dist is None or dist not in core:
                problems.append(f"{path.relative_to(ROOT)} imports '{name}' at module level")
    assert not problems, ("move these imports into the functions that need them, or add a core dependency:\n"
                          + "\n".join(problems))


BLOCKER = textwrap.dedent(
    """
    import importlib.abc, importlib.util, pkgutil, sys
    BLOCKED = set(sys.argv[1].split(","))

    class Block(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in BLOCKED:
                raise ModuleNotFoundError(f"No module named {name!r} (blocked by the test)")
            return None

    sys.meta_path.insert(0, Block())
    import fine2coarse
    assert fine2coarse.Config and fine2coarse.CuboidSet
    failed = []
    for info in pkgutil.walk_packages(fine2coarse.__path__, "fine2coarse."):
        if info.name.endswith("__main__"):  # runs the command line
            continue
        try:
            importlib.import_module(info.name)
        except ModuleNotFoundError as e:
            failed.append(f"{info.name}: {e}")
    loaded = sorted(m for m in sys.modules if m.split(".")[0] in BLOCKED)
    print("FAILED", failed)
    print("LOADED", loaded)
    sys.exit(1 if failed or loaded else 0)
    """
)


def test_import_without_viewers_and_widgets():
    """`import fine2coarse` and every module of it import with pyvista, matplotlib, ipywidgets, ... blocked."""
    r = _run([sys.executable, "-c", BLOCKER, ",".join(OPTIONAL)])
    assert r.returncode == 0, r.stdout + r.stderr


def test_the_blocker_blocks():
    """The check above is not vacuous: a blocked module really cannot be imported."""
    code = BLOCKER.replace("import fine2coarse\n", "import fine2coarse\nimport matplotlib\n", 1)
    r = _run([sys.executable, "-c", code, "matplotlib"])
    assert r.returncode != 0 and "blocked by the test" in r.stderr


def test_core_modules_import_quickly_and_lightly():
    r = _run([sys.executable, "-c", "import sys, fine2coarse.cli; "
              "print(sorted(m.split('.')[0] for m in sys.modules if m.split('.')[0] in %r))" % (OPTIONAL,)])
    assert r.returncode == 0 and r.stdout.strip() == "[]", r.stdout + r.stderr


# -------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("cmd", [[str(BIN / "fine2coarse")], [sys.executable, "-m", "fine2coarse"]],
                         ids=["console-script", "python-m"])
def test_command_line_help(cmd):
    if not Path(cmd[0]).exists():
        pytest.fail(f"{cmd[0]} is missing: install the package (pip install -e .)")
    r = _run(cmd + ["--help"], cwd="/")
    assert r.returncode == 0, r.stderr
    from fine2coarse.cli import COMMANDS

    for name in COMMANDS:
        assert name in r.stdout, name
    v = _run(cmd + ["--version"], cwd="/")
    assert v.returncode == 0 and PYPROJECT["project"]["version"] in v.stdout
    bare = _run(cmd, cwd="/")
    assert bare.returncode == 0 and "usage" in bare.stdout


def test_command_line_runs_a_command_and_rejects_bad_input():
    r = _run([str(BIN / "fine2coarse"), "schedule", "--epochs", "10", "--every", "5"])
    assert r.returncode == 0, r.stderr
    rows = [line.split() for line in r.stdout.splitlines()[1:]]
    assert [row[0] for row in rows] == ["0", "5", "10"] and rows[0][-1] == "128" and rows[-1][-1] == "7"
    bad = _run([str(BIN / "fine2coarse"), "schedule", "--kind", "sigmoid"])
    assert bad.returncode == 2 and "sigmoid" in bad.stderr
    err = _run([str(BIN / "fine2coarse"), "schedule", "--kappa-min", "200"])
    assert err.returncode == 2 and "kappa_min" in err.stderr and "Traceback" not in err.stderr
    unknown = _run([str(BIN / "fine2coarse"), "frobnicate"])
    assert unknown.returncode == 2 and "invalid choice" in unknown.stderr


def test_version_matches_pyproject():
    import fine2coarse

    assert fine2coarse.__version__ == PYPROJECT["project"]["version"]


def test_no_command_imports_another():
    """commands/ holds argument parsing and printing; what two commands share lives in the package (inputs.py,
    outputs.py, files.py), so no command module imports another (commands/__init__'s argparse types are shared)."""
    found = []
    for path in sorted((PACKAGE / "commands").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([node.module or ""] if isinstance(node, ast.ImportFrom) else
                     [a.name for a in node.names] if isinstance(node, ast.Import) else [])
            found += [f"{path.name}: {n}" for n in names if n.startswith("fine2coarse.commands.")]
    assert not found, found
