"""Measure the studies that run on the bundled data and write their numbers to docs/results/*.json.

    python scripts/make_results.py                 # run every study, write docs/results/<study>.json
    python scripts/make_results.py --only bundled  # one study
    python scripts/make_results.py --docs          # only refill the generated tables in README.md and docs/

Each file holds the study's question, the command that measured it, the commit it ran at and what the command
wrote. The tables between `<!-- results:NAME -->` and `<!-- /results -->` in README.md and docs/*.md are filled
from these files (`--docs`, also after every run); tests/test_results_numbers.py fails when a table or a number
quoted in the prose differs from them. Studies on data outside the repository (docs/real_meshes.md) keep recorded
values in docs/results/real_meshes.json, with the command and the commit that made them.
Runs with one torch thread (`make results`: 10-20 minutes on a 2-core machine shared with other work).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"
CATEGORIES = ("airplane", "chair", "human", "table")


def _refine_steps() -> int:
    sys.path.insert(0, str(ROOT))
    from fine2coarse.refine import DEFAULT_STEPS

    return DEFAULT_STEPS


def _evaluate_study(data: str, question: str):
    steps = _refine_steps()
    args = ["evaluate", "--checkpoint", "data_samples/checkpoints", "--data", data, "--split", "test",
            "--baselines", "--refine", str(steps)]

    def run(tmp: Path) -> dict:
        _cli(args + ["--out", str(tmp / "metrics.json"), "--no-progress"])
        return json.loads((tmp / "metrics.json").read_text())

    return {"question": question, "command": "fine2coarse " + " ".join(args)}, run


def _cosegment_study():
    args = ["cosegment", "--checkpoint", "data_samples/checkpoints/CAT[_fixed_count].pt", "--data",
            "data_samples/shapes", "--category", "CAT", "[--keep-surplus]"]

    def run(tmp: Path) -> dict:
        found = {}
        for cat in CATEGORIES:
            for name, extra in ((cat, []), (f"{cat}_fixed_count", []), (cat, ["--keep-surplus"])):
                key = name + ("_keep_surplus" if extra else "")
                out = tmp / f"{key}.json"
                _cli(["cosegment", "--checkpoint", f"data_samples/checkpoints/{name}.pt", "--data",
                      "data_samples/shapes", "--category", cat, "--out", str(out), "--no-progress", *extra])
                r = json.loads(out.read_text())[cat]
                found[key] = {"mAcc": r["mAcc"], "mIoU": r["mIoU"], "per_part": r["per_part"], "shapes": r["shapes"]}
        return found

    question = ("Do the shipped networks' cuboids keep their part from shape to shape (co-segmentation of the "
                "labelled bundled collections: the training shapes vote, the test shapes are scored)?")
    return {"question": question, "command": "fine2coarse " + " ".join(args)}, run


def _fine_tune_study():
    train = ["train", "--config", "cpu", "--init", "data_samples/checkpoints/chair.pt", "--data", "data_samples/real",
             "--category", "chair", "--set", "threads=1", "schedule=constant", "steps=1000", "warmup_steps=10"]
    evaluate = ["evaluate", "--checkpoint", "data_samples/checkpoints/chair.pt|FT/checkpoint.pt", "--data",
                "data_samples/real", "--split", "test", "--category", "chair"]

    def run(tmp: Path) -> dict:
        found = {}
        _cli(train + ["--out", str(tmp / "FT"), "--no-progress"])
        shipped, tuned = "data_samples/checkpoints/chair.pt", str(tmp / "FT" / "checkpoint.pt")
        for name, ckpt in (("shipped", shipped), ("fine_tuned", tuned)):
            out = tmp / f"{name}.json"
            _cli(["evaluate", "--checkpoint", ckpt, "--data", "data_samples/real", "--split", "test", "--category",
                  "chair", "--out", str(out), "--no-progress"])
            found[name] = json.loads(out.read_text())["chair"]["f2c"]
        return found

    question = ("What does fine-tuning the shipped chair network on the bundled real training chairs for 1000 steps "
                "(notebook 10, section 8) do on the real test chairs?")
    return {"question": question, "command": "fine2coarse " + " ".join(train) + " --out FT; fine2coarse "
            + " ".join(evaluate)}, run


def _merge_ratios_study():
    def run(tmp: Path) -> dict:
        import importlib.util

        import numpy as np

        from fine2coarse.abstraction import abstract_dataset
        from fine2coarse.checkpoints import load_model

        spec = importlib.util.spec_from_file_location("merge_ratios", ROOT / "scripts" / "merge_ratios.py")
        merge_ratios = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(merge_ratios)
        found = {}
        for cat in CATEGORIES:
            model, cfg, _ = load_model(ROOT / "data_samples" / "checkpoints" / f"{cat}.pt")
            found[cat] = {"theta_merge": cfg.merge_threshold_for(cat)}
            for keep in (False, True):
                items, _ = abstract_dataset(model, cfg, ROOT / "data_samples" / "shapes", split="test", category=cat,
                                            progress=False, merge_threshold=0, keep_surplus=keep)
                ratios = {Path(rec["source"]).stem: merge_ratios.largest_ratios(ab.kept, cfg.eps_size)[0]
                          for rec, _, ab in items}
                found[cat]["surplus_kept" if keep else "surplus_discarded"] = {
                    "largest_ratio": ratios, "min": float(np.nanmin(list(ratios.values()))),
                    "max": float(np.nanmax(list(ratios.values())))}
        return found

    question = ("Which bundled test shapes merge at their category's theta_merge: each shape's largest pair ratio "
                "V^ratio (the first greedy merge), with the surplus cuboids discarded and kept")
    return {"question": question, "command": "python scripts/merge_ratios.py [--keep-surplus]"}, run


STUDIES = {
    "bundled": lambda: _evaluate_study(
        "data_samples/shapes", "How do the shipped checkpoints score on the bundled procedural test shapes, against "
        "the baselines, with and without test-time refinement?"),
    "bundled_real": lambda: _evaluate_study(
        "data_samples/real", "How do the shipped chair and table checkpoints score on the bundled real (CC0) test "
        "furniture, never trained on, with and without refinement?"),
    "cosegment": _cosegment_study,
    "real_fine_tune": _fine_tune_study,
    "merge_ratios": _merge_ratios_study,
}


def _cli(args: list[str]) -> None:
    subprocess.run([sys.executable, "-m", "fine2coarse", *args], cwd=ROOT, check=True,
                   env={**os.environ, "OMP_NUM_THREADS": "1"})


def _commit() -> str:
    head = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], cwd=ROOT, capture_output=True, text=True)
    dirty = subprocess.run(["git", "status", "--porcelain", "--", "fine2coarse", "data_samples"], cwd=ROOT,
                           capture_output=True, text=True)
    return head.stdout.strip() + ("+uncommitted" if dirty.stdout.strip() else "")


def measure(name: str) -> Path:
    """Run study `name` and write docs/results/<name>.json (atomically)."""
    from fine2coarse.files import write_json

    info, run = STUDIES[name]()
    with tempfile.TemporaryDirectory() as tmp:
        results = run(Path(tmp))
    path = RESULTS / f"{name}.json"
    write_json(path, {"study": name, **info, "commit": _commit(), "torch_threads": 1, "results": results})
    return path


# ---- the generated tables ------------------------------------------------------------------------------------

METHODS = {
    "single_box": "`single_box` (one oriented box)",
    "kmeans_obb": "`kmeans_obb` (k-means boxes at κ_min)",
    "kmeans_obb_same_num": "`kmeans_obb_same_num` (k-means boxes, as many as f2c keeps on the shape)",
    "fixed_count": "`fixed_count` (same network, Γ = κ_min throughout)",
    "f2c": "`f2c` (fine to coarse, merged at θ_merge)",
    "f2c_with_surplus": "`f2c_with_surplus` (the same, surplus cuboids kept: the paper's Num)",
    "f2c_refined": "`f2c_refined` (refined, then merged at θ_merge)",
}
COLUMNS = (("num", "Num", lambda v: f"{v:.3g}" if v < 10 else f"{v:.1f}"), ("cd", "CD", lambda v: f"{v:.4f}"),
           ("iou", "IoU %", lambda v: f"{100 * v:.1f}"))
# the structure metrics (fine2coarse.metrics), shown when every row of a table has them
EXTRA_COLUMNS = (("fscore", "F-score %", lambda v: f"{100 * v:.1f}"),
                 ("stray_shapes", "shapes with a stray cuboid %", lambda v: f"{100 * v:.0f}"),
                 ("uncovered", "uncovered %", lambda v: f"{100 * v:.1f}"))


def _columns(rows) -> tuple:
    return COLUMNS + tuple(c for c in EXTRA_COLUMNS if all(c[0] in r for r in rows))


def metrics_table(results: dict) -> str:
    """One row per method, one column per metric, the categories side by side (`a / b / c`)."""
    cats = [c for c in CATEGORIES if c in results]
    methods = [m for m in METHODS if all(m in results[c] for c in cats)]
    columns = _columns([results[c][m] for c in cats for m in methods])
    head = [f"{label} {' / '.join(cats)}" if i == 0 else label for i, (_, label, _) in enumerate(columns)]
    lines = ["| method | " + " | ".join(head) + " |", "| --- |" + " --- |" * len(columns)]
    for method in methods:
        label = METHODS[method]
        cells = [" / ".join(fmt(results[c][method][key]) for c in cats) for key, _, fmt in columns]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def cosegment_table(results: dict) -> str:
    lines = ["| mAcc / mIoU | " + " | ".join(CATEGORIES) + " |", "| --- |" + " --- |" * len(CATEGORIES)]
    rows = (("", "`f2c` (`CAT.pt`)"), ("_fixed_count", "`fixed_count` (`CAT_fixed_count.pt`)"),
            ("_keep_surplus", "`f2c`, surplus cuboids kept (`--keep-surplus`)"))
    for suffix, label in rows:
        if not all(c + suffix in results for c in CATEGORIES):
            continue
        cells = [f"{results[c + suffix]['mAcc']:.3f} / {results[c + suffix]['mIoU']:.3f}" for c in CATEGORIES]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def rows_table(results: dict, labels: dict) -> str:
    """One row per entry of `results` ({name: {"num", "cd", "iou"}}), named by `labels`."""
    columns = _columns([results[name] for name in labels])
    lines = ["| | " + " | ".join(label for _, label, _ in columns) + " |", "| --- |" + " --- |" * len(columns)]
    for name, label in labels.items():
        lines.append(f"| {label} | " + " | ".join(fmt(results[name][key]) for key, _, fmt in columns) + " |")
    return "\n".join(lines)


def merge_ratios_table(results: dict) -> str:
    lines = ["| | θ_merge | largest V^ratio per shape (surplus discarded) | shapes above θ_merge | (surplus kept) |",
             "| --- | --- | --- | --- | --- |"]
    for cat in CATEGORIES:
        r = results[cat]
        d, k = r["surplus_discarded"], r["surplus_kept"]
        above = sum(v > r["theta_merge"] for v in d["largest_ratio"].values())
        lines.append(f"| {cat} | {r['theta_merge']} | {d['min']:.2f}–{d['max']:.3f} | "
                     f"{above} of {len(d['largest_ratio'])} | {k['min']:.2f}–{k['max']:.3f} |")
    return "\n".join(lines)


def recorded_table(table: dict) -> str:
    """A recorded table: {"columns": [...], "rows": [{"cells": [label, cell, ...], "commit": ...}, ...]}."""
    lines = ["| " + " | ".join(table["columns"]) + " |", "|" + " --- |" * len(table["columns"])]
    lines += ["| " + " | ".join(str(c) for c in row["cells"]) + " |" for row in table["rows"]]
    return "\n".join(lines)


def render(block: str) -> str:
    """The text of generated block `block` ("FILE" or "FILE:TABLE" under docs/results/)."""
    name, _, key = block.partition(":")
    data = json.loads((RESULTS / f"{name}.json").read_text())
    if name == "cosegment":
        text = cosegment_table(data["results"])
    elif name == "merge_ratios":
        text = merge_ratios_table(data["results"])
    elif name == "real_fine_tune":
        text = rows_table(data["results"], {"shipped": "`chair.pt`, as shipped",
                                            "fine_tuned": "fine-tuned 1000 steps on the real training chairs"})
    elif key:
        text = recorded_table(data["tables"][key])
    else:
        text = metrics_table(data["results"])
    if key:
        commits = sorted({row["commit"] for row in data["tables"][key]["rows"]})
        made = f"recorded at commit{'s' if len(commits) > 1 else ''} " + ", ".join(f"`{c}`" for c in commits)
        return f"{text}\n\n`{data['tables'][key]['command']}` ({made}; `docs/results/{name}.json`)"
    return f"{text}\n\n`{data['command']}` (commit `{data['commit']}`, `docs/results/{name}.json`)"


BLOCK = re.compile(r"<!-- results:(?P<name>[\w:]+) -->\n(?P<body>(?:(?!<!-- /?results).)*?)<!-- /results -->", re.S)


def fill(text: str) -> str:
    """`text` with every generated block refilled from docs/results/."""
    def block(m: re.Match) -> str:
        return f"<!-- results:{m.group('name')} -->\n{render(m.group('name'))}\n<!-- /results -->"

    return BLOCK.sub(block, text)


def documents() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def fill_documents() -> list[Path]:
    changed = []
    for path in documents():
        text = path.read_text()
        new = fill(text)
        if new != text:
            path.write_text(new)
            changed.append(path)
    return changed


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--only", nargs="+", choices=sorted(STUDIES), help="these studies only")
    p.add_argument("--docs", action="store_true", help="only refill the generated tables from docs/results/")
    args = p.parse_args(argv)
    if not args.docs:
        for name in args.only or STUDIES:
            print(f"make_results: wrote {measure(name).relative_to(ROOT)}", flush=True)
    for path in fill_documents():
        print(f"make_results: refilled {path.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
