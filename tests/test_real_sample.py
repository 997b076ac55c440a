"""The bundled real sample (data_samples/real): CC0 furniture in the dataset contract and the canonical frame."""

from pathlib import Path

import numpy as np

from fine2coarse.data.dataset import PreparedDataset

REAL = Path(__file__).resolve().parents[1] / "data_samples" / "real"


def test_real_sample_is_cc0_and_small():
    text = (REAL / "LICENSE.md").read_text()
    assert "CC0" in text
    ds = PreparedDataset(REAL)
    rows = ds.records()
    assert {r["category"] for r in rows} == {"chair", "table"}
    assert all(Path(r["source"]).name.startswith(("kenney_", "kaykit_")) for r in rows)
    assert {r["split"] for r in rows} == {"train", "test"}
    assert sum(p.stat().st_size for p in REAL.rglob("*") if p.is_file()) < 5 * 2**20


def test_real_sample_shapes_are_normalised_upright_and_face_plus_z():
    ds = PreparedDataset(REAL)
    backs = []
    for r in ds.records():
        x = ds.load(r)["surface_points"].astype(np.float64)
        lo, hi = x.min(0), x.max(0)
        assert np.all(np.abs(x) <= 0.5 + 1e-4)  # stored at 14 bits
        assert 0.97 < np.linalg.norm(hi - lo) <= 1.0 + 1e-4 and np.allclose((lo + hi) / 2, 0, atol=0.02)
        top = x[x[:, 1] > hi[1] - 0.25 * (hi[1] - lo[1])]
        if r["category"] == "chair" and np.abs(top[:, [0, 2]].mean(0)).max() > 0.05:
            backs.append(top[:, 2].mean() < 0)  # a chair with a back: the back (top quarter) at -z
        else:
            assert hi[0] - lo[0] >= hi[2] - lo[2] - 1e-6  # tables and seats without a back: the longer side along x
    assert len(backs) >= 15 and all(backs), f"{backs.count(False)} of {len(backs)} chairs face -z"
