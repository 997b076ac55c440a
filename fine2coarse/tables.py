"""The reconstruction table as text: the paper's layout of `evaluate`'s result, and the claim it must support.

    >>> table, rows = evaluate.evaluate(["chair.pt"], "data_samples/shapes")       # doctest: +SKIP
    >>> print(format_table(table)); print("\n".join(check_against_kmeans(table)))   # doctest: +SKIP

`table` is evaluate.py's `{category: {method: {"num", "cd", "iou"}, "merge_sweep": {...}}}` (IoU a fraction).
"""

from __future__ import annotations

ORDER = ("single_box", "kmeans_obb", "kmeans_obb_same_num", "fixed_count_unmerged", "fixed_count", "f2c_unmerged",
         "f2c", "f2c_with_surplus",
         "f2c_refined_unmerged", "f2c_refined")

# (metric, label, format): the paper's three, then structure (metrics.py): F-score at tau = 0.02, the share of shapes
# with a stray cuboid, the share of the surface no cuboid covers
BLOCKS = (("num", "Num↓", "{:10.2f}"), ("cd", "CD↓", "{:10.4f}"), ("iou", "IoU%↑", "{:10.1f}"),
          ("fscore", "F↑", "{:10.3f}"), ("stray_shapes", "Stray%↓", "{:10.1f}"), ("uncovered", "Uncov%↓", "{:10.1f}"))
PERCENT = ("iou", "stray_shapes", "uncovered")


def format_table(table: dict) -> str:
    """The paper's layout: Num / CD / IoU% blocks, then F-score / Stray% (shapes with a stray cuboid) / Uncov%
    (surface uncovered), one row per method, one column per category;
    then the merge sweep, one row per θ_merge with Num, CD, IoU% per category."""
    cats = list(table)
    methods = [m for m in ORDER if any(m in table[c] for c in cats)]
    methods += sorted({m for c in cats for m in table[c] if m not in methods and m != "merge_sweep"})
    w = max([len(m) for m in methods] + [8])
    lines = [f"{'':6}{'method':<{w}} " + " ".join(f"{c:>10}" for c in cats)]
    for metric, label, fmt in BLOCKS:
        lines.append("-" * len(lines[0]))
        for k, m in enumerate(methods):
            vals = []
            for c in cats:
                v = table[c].get(m, {}).get(metric)
                vals.append(f"{'-':>10}" if v is None else fmt.format(v * 100 if metric in PERCENT else v))
            lines.append(f"{label if k == 0 else '':6}{m:<{w}} " + " ".join(vals))
    sweep_cats = [c for c in cats if "merge_sweep" in table[c]]
    if sweep_cats:
        lines.append("")
        lines.append("merge sweep (f2c merged at theta_merge; 'w/o' = unmerged)")
        head = f"{'theta':>6} " + " ".join(f"{c + ' Num':>12} {'CD':>7} {'IoU%':>6}" for c in sweep_cats)
        lines.append(head)
        lines.append("-" * len(head))
        thetas = list(table[sweep_cats[0]]["merge_sweep"])
        for t in thetas + ["w/o"]:
            cells = []
            for c in sweep_cats:
                v = table[c]["merge_sweep"].get(t) if t != "w/o" else table[c].get("f2c_unmerged")
                cells.append(f"{v['num']:12.2f} {v['cd']:7.4f} {v['iou'] * 100:6.1f}" if v else f"{'-':>27}")
            lines.append(f"{t:>6} " + " ".join(cells))
    return "\n".join(lines)


def check_against_kmeans(table: dict) -> list[str]:
    """The claim the table must support: f2c beats kmeans_obb on IoU and CD at the same or a lower Num.
    -> one line per category saying whether it holds (with the numbers)."""
    out = []
    for cat, entry in table.items():
        if "f2c" not in entry or "kmeans_obb" not in entry:
            continue
        a, b = entry["f2c"], entry["kmeans_obb"]
        ok = a["iou"] > b["iou"] and a["cd"] < b["cd"] and a["num"] <= b["num"] + 1e-9
        out.append(
            f"{cat}: f2c {'beats' if ok else 'does NOT beat'} kmeans_obb "
            f"(Num {a['num']:.2f} vs {b['num']:.2f}, CD {a['cd']:.5f} vs {b['cd']:.5f}, "
            f"IoU {a['iou'] * 100:.2f}% vs {b['iou'] * 100:.2f}%)"
        )
    return out
