"""The demo end to end on the bundled samples (two categories, few shapes): report, pictures, real furniture."""

import json

import pytest

pytestmark = pytest.mark.slow


def test_demo_on_two_categories_writes_report_pictures_and_real_shapes(tmp_path, monkeypatch):
    monkeypatch.setenv("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    monkeypatch.setenv("PYVISTA_OFF_SCREEN", "true")
    from fine2coarse import course
    from fine2coarse.checkpoints import load_model
    from fine2coarse.demo import run_demo

    out = tmp_path / "demo"
    result = run_demo(out=out, categories=["chair", "table"], pictures=2, limit=2, progress=False)
    report = (out / "report.md").read_text()
    assert "## Real furniture" in report and "real_chair.png" in report
    for name in ("chair.png", "real_chair.png", "real_table.png"):
        assert (out / "pictures" / name).stat().st_size > 10_000, name
    real = json.loads((out / "real_metrics.json").read_text())
    assert set(real) >= {"chair", "table"}
    for cat in ("chair", "table"):
        raw, refined = real[cat]["f2c_unmerged"], real[cat]["f2c_refined_unmerged"]
        # refinement fits the cuboids to the shape; its structure moves cover more of the surface with at most
        # 2 kappa_min cuboids (refine.max_cuboids)
        assert refined["cd"] < raw["cd"] and refined["uncovered"] < raw["uncovered"]
        cfg = load_model(course.checkpoint(cat))[1]
        assert 1 <= refined["num"] <= 2 * cfg.kappa_min_for(cat)
        # merged at theta_merge, a refined set can merge more than the network's (touching cuboids)
        assert real[cat]["f2c_refined"]["num"] <= refined["num"] + 1e-9
    assert result["real"] == real
    # a second run redoes nothing: the files keep their times
    stamps = {p: p.stat().st_mtime_ns for p in out.rglob("*.png")}
    run_demo(out=out, categories=["chair", "table"], pictures=2, limit=2, progress=False)
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*.png")} == stamps
