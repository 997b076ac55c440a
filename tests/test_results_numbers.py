"""Every number quoted in README.md, docs/*.md and the notebooks' prose is tied to docs/results/*.json.

Two rules. The tables between `<!-- results:NAME -->` and `<!-- /results -->` must be exactly what
`scripts/make_results.py --docs` fills in from the results files. Every other decimal number in the prose (outside
code: fenced blocks and inline `code`) must be a value of a results file, at the precision quoted (a share may be
quoted as a percentage), or of data_samples/checkpoints/summary.json, which `scripts/make_checkpoints.py
--summaries` writes; measurements are quoted with a decimal point, so a settings integer ("8 test shapes") is not
checked. Parameters the prose names (γ > 0.5, a learning rate) are listed in PARAMETERS, once for every file.
"""

from __future__ import annotations

import importlib.util
import json
import math
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NUMBER = re.compile(r"(?<![\w.−-])\d+\.\d+(?![\w.-])")

# Settings and constants the prose names, not measurements (value: what it is).
PARAMETERS = {
    "0.5": "the existence threshold γ > 0.5, schedule_span, mirror probability",
    "0.01": "the 1 % surplus share",
    "0.02": "refinement's learning rate, the F-score distance",
    "0.03": "the cpu preset's lambda_abs, a learning rate measured",
    "0.2": "augment_scale",
    "1.0": "a merge threshold, latent_init_std",
    "1.2": "the paper's alpha, a merge threshold",
    "0.8": "the paper's beta",
    "3.10": "the Python version",
    "0.47": "t_pose_labels: legs below 0.47 of the height (scripts/collect_real_meshes.py)",
    "0.86": "t_pose_labels: head and neck above 0.86 of the height",
    "1.172": "1/cos²(π/8), the volume ratio of two cuboids twisted by 45°",
    "1.17": "the same, rounded",
    "0.001": "a CD difference the course asks about",
    "1.048": "notebook 07's worked example: 2(0.1 + ε)/(0.2 + ε)",
    "1.032": "the same example's second merge, (0.3 + 2ε)/(0.3 + ε)",
    "1.04": "a merge threshold between the example's two ratios",
}


# What a document may quote beyond docs/results/: the files the commands it describes wrote.
CKPTS = ROOT / "data_samples" / "checkpoints"
def _logs():
    """The shipped checkpoints' training logs (one record per epoch)."""
    return [json.loads(line) for p in sorted(CKPTS.glob("*.log.jsonl")) for line in p.read_text().splitlines()]


def _cached_runs():
    """The course's cached small runs (notebooks/solutions/cache/): each run's result and its last epoch."""
    runs = [json.loads(p.read_text()) for p in sorted((ROOT / "notebooks" / "solutions" / "cache").glob("*.json"))]
    return [{"result": r["result"], "last": r["log"][-1]} for r in runs]


EXTRA_SOURCES = {
    "notebooks/00_big_picture.py": _logs,
    "notebooks/06_cpu_training.py": _logs,
    "notebooks/solutions/06_cpu_training_solutions.py": _cached_runs,
}

# Numbers quoted but not in a results file yet, with what they are. The list must be exact: the test fails when
# one of them is no longer quoted (take it out) as well as when an unlisted one is.
NOT_YET_TIED: dict[str, set[str]] = {}


def _load_make_results():
    spec = importlib.util.spec_from_file_location("make_results", ROOT / "scripts" / "make_results.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


make_results = _load_make_results()


def _result_files() -> list[Path]:
    """docs/results/, and the shipped checkpoints' summary (what scripts/make_checkpoints.py --summaries wrote)."""
    return [*sorted((ROOT / "docs" / "results").glob("*.json")), ROOT / "data_samples" / "checkpoints" / "summary.json"]


def _known(paths, objects=()) -> tuple[list[float], set[str]]:
    """The numeric values of the files (and objects) and every number written inside their strings."""
    values, texts = [], set()

    def walk(x):
        if isinstance(x, bool):
            return
        if isinstance(x, (int, float)):
            values.append(float(x))
        elif isinstance(x, str):
            texts.update(NUMBER.findall(x))
        elif isinstance(x, dict):
            for v in x.values():
                walk(v)
        elif isinstance(x, list):
            for v in x:
                walk(v)

    for path in paths:
        walk(json.loads(Path(path).read_text()))
    walk(list(objects))
    return values, texts


def is_tied(quoted: str, values, texts) -> bool:
    """Is the decimal `quoted` a value of the results files at its precision (or the same as a share in %)?"""
    if quoted in texts or quoted in PARAMETERS:
        return True
    places = len(quoted.split(".")[1])
    q = float(quoted)
    tol = 0.5 * 10 ** -places + 1e-12
    return any(abs(v - q) <= tol or (0 <= v <= 1 and abs(100 * v - q) <= tol) for v in values if math.isfinite(v))


def _strip_code(text: str) -> str:
    text = re.sub(r"```.*?```", "", text, flags=re.S)
    return re.sub(r"`[^`\n]*`", "", text)


def markdown_prose(text: str) -> str:
    """A markdown document without its generated tables and its code."""
    return _strip_code(make_results.BLOCK.sub("", text))


def notebook_prose(text: str) -> str:
    """The markdown cells of a jupytext percent notebook, without their code."""
    lines, markdown = [], False
    for line in text.split("\n"):
        if line.startswith("# %%"):
            markdown = "[markdown]" in line
        elif markdown and line.startswith("#"):
            lines.append(line[2:])
    return _strip_code("\n".join(lines))


def documents():
    docs = [(p, markdown_prose) for p in make_results.documents()]
    notebooks = sorted((ROOT / "notebooks").glob("*.py")) + sorted((ROOT / "notebooks" / "solutions").glob("*.py"))
    return docs + [(p, notebook_prose) for p in notebooks]


def untied_numbers(text: str, prose, values, texts) -> list[str]:
    return [n for n in NUMBER.findall(prose(text)) if not is_tied(n, values, texts)]


@pytest.mark.parametrize("path", make_results.documents(), ids=lambda p: p.name)
def test_generated_tables_are_the_results_files(path):
    text = path.read_text()
    for m in make_results.BLOCK.finditer(text):
        expected = make_results.fill(m.group(0))
        assert m.group(0) == expected, (
            f"{path.name}: the table 'results:{m.group('name')}' differs from docs/results/; "
            "run python scripts/make_results.py --docs")


@pytest.mark.parametrize("path,prose", documents(), ids=lambda x: getattr(x, "name", ""))
def test_every_quoted_number_is_in_a_results_file(path, prose):
    name = path.relative_to(ROOT).as_posix()
    values, texts = _known(_result_files(), EXTRA_SOURCES.get(name, list)())
    untied = set(untied_numbers(path.read_text(), prose, values, texts))
    pending = NOT_YET_TIED.get(name, set())
    assert untied <= pending, (f"{name}: {sorted(untied - pending)} quoted but in no docs/results/*.json "
                               "(measure them into a results file, or quote the file's values)")
    assert pending <= untied, f"{name}: {sorted(pending - untied)} no longer quoted untied: drop them from NOT_YET_TIED"


SOURCE = re.compile(r"docs/results/(\w+)\.json|<!-- results:(\w+)")


def sections(text: str) -> list[tuple[str, str]]:
    """(heading, body) of every `## ` section of a markdown document (the text above the first one too)."""
    parts = re.split(r"^## (.*)$", text, flags=re.M)
    return [("", parts[0])] + list(zip(parts[1::2], parts[2::2]))


def section_untied(body: str) -> set[str]:
    """The numbers of a section's prose that are not in the results files the section names (its tables and the
    docs/results/*.json it cites; every file when it names none)."""
    names = {a or b for a, b in SOURCE.findall(body)}
    files = [ROOT / "docs" / "results" / f"{n}.json" for n in sorted(names)]
    files = [f for f in files if f.is_file()] or _result_files()
    values, texts = _known(files + [CKPTS / "summary.json"])
    return {n for n in NUMBER.findall(markdown_prose(body)) if not is_tied(n, values, texts)}


@pytest.mark.parametrize("path", make_results.documents(), ids=lambda p: p.name)
def test_a_section_quotes_the_results_files_it_names(path):
    """Stricter for README and docs/: a section with results tables or citing a results file quotes those files."""
    for heading, body in sections(path.read_text()):
        untied = section_untied(body)
        assert not untied, f"{path.name}, section {heading!r}: {sorted(untied)} are not in the results files it names"


def markdown_cells(text: str) -> list[str]:
    """The markdown cells of a jupytext percent notebook, each as its markdown (code spans kept)."""
    cells = re.split(r"^# %%.*$", text, flags=re.M)
    heads = re.findall(r"^# %%.*$", text, flags=re.M)
    return ["\n".join(line[2:] for line in c.split("\n") if line.startswith("#"))
            for h, c in zip(heads, cells[1:]) if "[markdown]" in h]


@pytest.mark.parametrize("path", [p for p, prose in documents() if prose is notebook_prose], ids=lambda p: p.name)
def test_a_notebook_cell_quotes_the_results_files_it_cites(path):
    """A markdown cell that cites docs/results/X.json quotes that file's numbers (not any file's)."""
    for cell in markdown_cells(path.read_text()):
        if SOURCE.search(cell) is None:
            continue
        untied = section_untied(cell)
        assert not untied, f"{path.name}: {sorted(untied)} are not in the results files the cell cites:\n{cell[:300]}"


def test_a_changed_number_fails(tmp_path):
    """Both rules fail when a quoted number and the file differ."""
    values, texts = _known(_result_files())
    bundled = json.loads((ROOT / "docs" / "results" / "bundled.json").read_text())
    iou = 100 * bundled["results"]["chair"]["f2c"]["iou"]
    shifted = (f"{iou + d:.1f}" for d in (0.3, 0.7, 1.3, 2.9, 4.1, 6.7))
    wrong = next(n for n in shifted if not is_tied(n, values, texts))
    assert untied_numbers(f"chairs score {iou:.1f} %", markdown_prose, values, texts) == []
    assert untied_numbers(f"chairs score {wrong} %", markdown_prose, values, texts) == [wrong]
    assert untied_numbers(f"```\nchairs score {wrong} %\n```", markdown_prose, values, texts) == []
    assert untied_numbers(f"# %% [markdown]\n# chairs {wrong} %\n# %%\n# {wrong}", notebook_prose,
                          values, texts) == [wrong]
    # a generated table whose file changed is stale
    text = "<!-- results:bundled -->\n" + make_results.render("bundled") + "\n<!-- /results -->"
    assert make_results.fill(text) == text
    stale = text.replace(f"{iou:.1f}", wrong, 1)
    assert make_results.fill(stale) != stale
    # a section that names bundled.json may not quote the co-segmentation file's numbers
    in_bundled = _known([ROOT / "docs" / "results" / "bundled.json", CKPTS / "summary.json"])
    cosegment = json.loads((ROOT / "docs" / "results" / "cosegment.json").read_text())["results"]
    other = next(n for n in (f"{r['mAcc']:.3f}" for r in cosegment.values()) if not is_tied(n, *in_bundled))
    assert section_untied(f"{text}\n\nchairs {iou:.1f} %, co-segmentation {other}\n") == {other}
    assert section_untied(f"chairs {iou:.1f} %, co-segmentation {other}\n") == set()  # no file named: all of them
    cell = f"# %% [markdown]\n# chairs {iou:.1f} %, coseg {other} (`docs/results/bundled.json`)\n# %%\nx = 1\n"
    assert [section_untied(c) for c in markdown_cells(cell)] == [{other}]


def test_every_document_has_prose_the_check_reads():
    """The readers find the prose: README and results.md quote numbers that the check ties."""
    values, texts = _known(_result_files())
    for name in ("README.md", "docs/results.md"):
        prose = markdown_prose((ROOT / name).read_text())
        assert NUMBER.findall(prose) or name == "README.md", name
    assert make_results.BLOCK.search((ROOT / "README.md").read_text()), "README.md has no generated results table"
    results_prose = markdown_prose((ROOT / "docs" / "results.md").read_text())
    assert all(is_tied(n, values, texts) for n in NUMBER.findall(results_prose))


def _anchor(heading: str) -> str:
    """GitHub's anchor of a markdown heading: lower case, punctuation dropped, spaces as hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def test_every_pointer_to_docs_results_names_a_section():
    """Every pointer to a section of docs/results.md (the evidence of a DECISION) names a heading there."""
    anchors = {_anchor(h) for h, _ in sections((ROOT / "docs" / "results.md").read_text()) if h}
    files = [p for d in ("fine2coarse", "scripts", "benchmarks", "tests", "notebooks", "docs")
             for p in (ROOT / d).rglob("*") if p.suffix in (".py", ".md")] + [ROOT / "README.md"]
    missing = [f"{p.relative_to(ROOT)}: #{a}" for p in files
               for a in re.findall(r"results\.md#([\w-]+)", p.read_text(errors="replace")) if a not in anchors]
    assert not missing, "pointers to sections docs/results.md does not have:\n" + "\n".join(missing)
    assert _anchor("The paper's count") == "the-papers-count" and _anchor("Merging at θ_merge") == "merging-at-θ_merge"
