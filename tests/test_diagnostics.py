"""diagnostics.fit_along: the fit of a run's training shapes at fractions of its steps, from its log."""

import pytest
from synthetic_shapes import SyntheticTables

from fine2coarse.config import preset
from fine2coarse.diagnostics import FIT_AT, fit_along
from fine2coarse.train import read_log, train


def test_fit_along_is_the_windowed_mean_of_the_weighted_reconstruction_terms():
    cfg = preset("cpu").replace(lambda_surf=1.0, lambda_vol=10.0)
    # 100 epochs of 4 steps: steps_done 4, 8, ..., 400; the count falls by one every 4 epochs
    log = [{"epoch": e, "steps_done": 4 * (e + 1), "target_count": 32 - e // 4, "L_surf": 0.5 + e, "L_vol": 0.01 * e,
            "L_abs": 99.0} for e in range(100)]
    got = fit_along(log, cfg, at=(0.1, 0.5, 1.0), window=0.02)
    # brute force: q S = 40 / 200 / 400 steps, window 8 steps: epochs with steps_done in (32, 40], (192, 200], ...
    for g, q in zip(got, (0.1, 0.5, 1.0)):
        near = [r for r in log if q * 400 - 8 < r["steps_done"] <= q * 400]
        assert len(near) == 2
        want = sum(1.0 * r["L_surf"] + 10.0 * r["L_vol"] for r in near) / 2  # L_abs is not part of the fit
        assert g["at"] == q and g["rec"] == pytest.approx(want, rel=1e-12)
        assert g["count"] == near[-1]["target_count"]
    assert [g["count"] for g in got] == [32 - 9 // 4, 32 - 49 // 4, 32 - 99 // 4]
    # a window narrower than one epoch still takes the epoch at or before q
    one = fit_along(log, cfg, at=(0.5,), window=0.001)[0]
    assert one["rec"] == pytest.approx(0.5 + 49 + 10.0 * 0.49)
    with pytest.raises(ValueError, match="no epoch records"):
        fit_along([{"note": "no epochs"}], cfg)


def test_fit_along_a_smoke_run_follows_gamma_and_the_loss(tmp_path):
    cfg = preset("smoke").replace(epochs=20, kappa_max=16, kappa_min=4, device="cpu")
    train(cfg, tmp_path, dataset=SyntheticTables(8, cfg.num_points, cfg.num_volume_points), progress=False)
    fit = fit_along(read_log(tmp_path), cfg)
    assert [f["at"] for f in fit] == list(FIT_AT)
    counts = [f["count"] for f in fit]
    assert counts == sorted(counts, reverse=True) and counts[0] > 4 and counts[-1] == 4
    assert fit[-1]["rec"] < fit[0]["rec"]  # the smoke run learns (as test_train's smoke run)
