"""The tree passes ruff (configured in pyproject.toml), and docstrings and comments cite only files that exist."""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys
import tokenize
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.skipif(importlib.util.find_spec("ruff") is None, reason="ruff is not installed (pip install -e '.[dev]')")
def test_ruff_passes_on_the_tree():
    out = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", "--output-format", "concise", "."],
                         cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, f"ruff check . found:\n{out.stdout[-4000:]}{out.stderr[-2000:]}"


def test_ruff_config_selects_the_rules_and_dev_installs_it():
    import tomllib

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    lint = project["tool"]["ruff"]["lint"]
    assert {"E", "F", "W", "I"} <= set(lint["select"])
    assert project["tool"]["ruff"]["line-length"] == 120
    assert any(r.startswith("ruff") for r in project["project"]["optional-dependencies"]["dev"])
    hooks = (ROOT / ".pre-commit-config.yaml").read_text()
    assert "repo: local" in hooks and "jupytext --sync" in hooks and "ruff check" in hooks


# -------------------------------------------------------------------------------------------------
# Docstrings and comments cite only files that exist
CITING = [ROOT / "fine2coarse", ROOT / "scripts", ROOT / "benchmarks"]
TOP = ("fine2coarse", "tests", "notebooks", "docs", "scripts", "benchmarks", "data_samples", ".ci")
# A repository path: a top-level folder, then path parts, ending in a file name with an extension.
PATH = re.compile(r"(?<![\w./-])((?:%s)/(?:[\w.-]+/)*[\w-]+\.[A-Za-z]{1,5})\b" % "|".join(re.escape(t) for t in TOP))
# A module file named by its package-relative path (e.g. `data/prepare.py`, `commands/abstract.py`).
MODULE = re.compile(r"(?<![\w./-])((?:data|downstream|commands|vis|generators)/[\w/]*\w+\.py)\b")


def _prose(path: Path) -> list[tuple[int, str]]:
    """(line, text) of every comment and string literal of a Python file (docstrings included)."""
    out = []
    with open(path, "rb") as f:
        for tok in tokenize.tokenize(f.readline):
            if tok.type in (tokenize.COMMENT, tokenize.STRING):
                out.append((tok.start[0], tok.string))
    return out


def cited_paths(path: Path) -> list[tuple[int, str]]:
    """(line, repository path) of each file a Python file's comments and strings cite."""
    found = []
    for line, text in _prose(path):
        for m in PATH.finditer(text):
            found.append((line, m.group(1)))
        for m in MODULE.finditer(text):
            if not PATH.fullmatch(m.group(1)):
                found.append((line, "fine2coarse/" + m.group(1)))
    return found


def _exists(rel: str) -> bool:
    # Globs in a citation (`data_samples/checkpoints/*.pt`) are not paths; outputs/ is made by runs.
    return "*" in rel or (ROOT / rel).exists()


def test_the_citation_scan_finds_real_and_missing_paths(tmp_path):
    sample = tmp_path / "sample.py"
    sample.write_text('"""See fine2coarse/geometry.py and tests/test_nothing_here.py."""\n'
                      "# the prepare step (data/prepare.py), notebooks/99_missing.py\nx = 1\n")
    cited = [p for _, p in cited_paths(sample)]
    assert cited == ["fine2coarse/geometry.py", "tests/test_nothing_here.py", "notebooks/99_missing.py",
                     "fine2coarse/data/prepare.py"], cited
    assert [p for p in cited if not _exists(p)] == ["tests/test_nothing_here.py", "notebooks/99_missing.py"]


def test_docstrings_and_comments_cite_only_files_that_exist():
    missing = []
    for folder in CITING:
        for path in sorted(folder.rglob("*.py")):
            for line, rel in cited_paths(path):
                if not _exists(rel):
                    missing.append(f"{path.relative_to(ROOT)}:{line}: {rel}")
    assert not missing, "cited files that do not exist:\n" + "\n".join(missing)


# -------------------------------------------------------------------------------------------------
# Module docstrings say what a module is for; the evidence for its decisions lives in docs/results.md
MAX_MODULE_DOCSTRING = 40


def long_module_docstrings(paths, limit: int = MAX_MODULE_DOCSTRING) -> list[str]:
    """'file: N lines' for every module whose docstring is longer than `limit` lines."""
    import ast

    long = []
    for path in paths:
        doc = ast.get_docstring(ast.parse(Path(path).read_text()), clean=False)
        if doc is not None and len(doc.splitlines()) > limit:
            name = Path(path).relative_to(ROOT) if Path(path).is_relative_to(ROOT) else Path(path).name
            long.append(f"{name}: {len(doc.splitlines())} lines")
    return long


def test_long_module_docstrings_are_found(tmp_path):
    short, long = tmp_path / "short.py", tmp_path / "long.py"
    short.write_text('"""One line."""\nx = 1\n')
    long.write_text('"""Many lines.\n' + "more\n" * MAX_MODULE_DOCSTRING + '"""\nx = 1\n')
    found = [x.split(": ")[1] for x in long_module_docstrings([short, long], MAX_MODULE_DOCSTRING)]
    assert found == [f"{MAX_MODULE_DOCSTRING + 1} lines"]


def test_module_docstrings_are_at_most_40_lines():
    paths = [p for folder in CITING for p in sorted(folder.rglob("*.py"))] + sorted((ROOT / "tests").glob("*.py"))
    long = long_module_docstrings(paths)
    assert not long, f"module docstrings over {MAX_MODULE_DOCSTRING} lines (move the evidence to docs/results.md):\n" \
        + "\n".join(long)


def test_the_checkpoint_script_says_what_it_does_in_20_lines():
    """scripts/make_checkpoints.py tells how the shipped checkpoints are made; the history is in docs/results.md."""
    assert not long_module_docstrings([ROOT / "scripts" / "make_checkpoints.py"], limit=20)
