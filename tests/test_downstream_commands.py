"""The cosegment, cluster, retrieve and symmetry commands end to end: procedural airplanes are generated,
prepared and a network smoke-trained on them (seconds); then each command runs from the checkpoint and
the dataset and its JSON is checked. The shipped checkpoints are used too when data_samples/ has them."""

import json
from pathlib import Path

import numpy as np
import pytest

from fine2coarse.cli import main
from fine2coarse.cuboids import CuboidSet

REPO = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    from fine2coarse.config import preset
    from fine2coarse.train import train

    root = tmp_path_factory.mktemp("downstream")
    assert main(["generate", "--category", "airplane", "--count", "10", "--out", str(root / "meshes"), "--quiet"]) == 0
    assert main(["prepare", str(root / "meshes"), "--out", str(root / "data"), "--no-occupancy",
                 "--volume-points", "1024", "--quiet"]) == 0
    cfg = preset("smoke").replace(epochs=3)
    train(cfg, root / "run", data=root / "data", category="airplane", progress=False)
    return root, root / "run" / "checkpoint.pt", root / "data"


def _check_coseg(path: Path, category: str):
    scores = json.loads(path.read_text())
    assert list(scores) == [category]
    s = scores[category]
    assert 0 <= s["mAcc"] <= 1 and 0 <= s["mIoU"] <= 1
    assert set(s["per_part"]) == {"body", "wing", "tail", "engine"} if category == "airplane" else s["per_part"]
    for v in s["per_part"].values():
        assert 0 <= v["acc"] <= 1 and 0 <= v["iou"] <= 1
    # mIoU is the mean over shapes of the per-shape mean, which equals the mean of the per-part means.
    assert s["mIoU"] == pytest.approx(np.mean([v["iou"] for v in s["per_part"].values()]))
    return s


def test_cosegment_command(trained, capsys):
    root, ckpt, data = trained
    out = root / "coseg.json"
    assert main(["cosegment", "--checkpoint", str(ckpt), "--data", str(data), "--out", str(out), "--no-progress"]) == 0
    s = _check_coseg(out, "airplane")
    assert s["shapes"] == 2 and s["train_shapes"] == 8 and s["key"] == "ancestors"
    assert set(s["labels"].values()) <= {"body", "wing", "tail", "engine"}
    assert "mIoU" in capsys.readouterr().out
    # Unmerged cuboids vote by their global index.
    out2 = root / "coseg_index.json"
    assert main(["cosegment", "--checkpoint", str(ckpt), "--data", str(data), "--out", str(out2),
                 "--merge-threshold", "0", "--no-progress"]) == 0
    s2 = json.loads(out2.read_text())["airplane"]
    assert s2["key"] == "index" and all(int(k) < 64 for k in s2["labels"])


def test_cluster_and_retrieve_commands(trained):
    root, ckpt, data = trained
    out = root / "clusters.json"
    pic = root / "clusters.png"
    assert main(["cluster", "--checkpoint", str(ckpt), "--data", str(data), "--out", str(out), "--k", "3",
                 "--picture", str(pic), "--no-progress"]) == 0
    c = json.loads(out.read_text())
    assert c["k"] == 3 and len(c["shapes"]) == 10
    assert sorted(sum(c["clusters"], [])) == sorted(s["source"] for s in c["shapes"])
    assert {s["subtype"] for s in c["shapes"]} == {"airliner", "fighter", "light"}
    assert 0 < c["purity"] <= 1 and -1 <= c["adjusted_rand"] <= 1
    assert pic.stat().st_size > 1000
    out = root / "retrieval.json"
    assert main(["retrieve", "--checkpoint", str(ckpt), "--data", str(data), "--out", str(out), "--top-k", "3",
                 "--query", "airplane_0001.ply", "--no-progress"]) == 0
    r = json.loads(out.read_text())
    (q,) = r["queries"]
    assert q["source"] == "airplane_0001.ply" and len(q["neighbours"]) == 3
    assert all(n["source"] != q["source"] for n in q["neighbours"])
    d = [n["distance"] for n in q["neighbours"]]
    assert d == sorted(d) and 0 <= r["precision_at_k"] <= 1


def test_symmetry_command_on_a_dataset_and_on_a_mesh(trained, capsys):
    root, ckpt, data = trained
    out = root / "sym"
    assert main(["symmetry", "--checkpoint", str(ckpt), "--data", str(data), "--split", "test", "--out", str(out),
                 "--pictures", "--no-progress"]) == 0
    files = sorted(out.glob("*.json"))
    assert len(files) == 2 and len(list(out.glob("*.png"))) == 2
    for f in files:
        d = json.loads(f.read_text())
        cub = CuboidSet.from_dict(d, source=str(f))  # the cuboids as `abstract` writes them
        assert sorted(sum(d["groups"], [])) == list(range(len(cub)))
        assert d["theta_sym"] == 5e-4 and (cub.existence > 0.5).all()
    # Resume: finished shapes are not redone.
    mtime = files[0].stat().st_mtime_ns
    assert main(["symmetry", "--checkpoint", str(ckpt), "--data", str(data), "--split", "test", "--out", str(out),
                 "--no-progress"]) == 0
    assert files[0].stat().st_mtime_ns == mtime
    mesh = root / "meshes" / "airplane_0003.ply"
    assert main(["symmetry", str(mesh), "--checkpoint", str(ckpt), "--out", str(root / "sym1"), "--no-progress"]) == 0
    d = json.loads((root / "sym1" / "airplane_0003.json").read_text())
    assert d["source"] == str(mesh) and "groups" in d


def test_commands_name_bad_inputs(trained, tmp_path, capsys):
    root, ckpt, data = trained
    assert main(["symmetry", "--checkpoint", str(ckpt), "--out", str(tmp_path / "s")]) == 2
    assert "exactly one" in capsys.readouterr().err
    assert main(["cosegment", "--checkpoint", str(tmp_path / "none.pt"), "--data", str(data), "--out",
                 str(tmp_path / "c.json")]) == 2
    assert "none.pt: no such checkpoint" in capsys.readouterr().err
    assert main(["cluster", "--checkpoint", str(ckpt), "--data", str(data), "--out", str(tmp_path / "c.json"),
                 "--k", "50", "--no-progress"]) == 2
    assert "k = 50" in capsys.readouterr().err
    assert main(["retrieve", "--checkpoint", str(ckpt), "--data", str(data), "--out", str(tmp_path / "r.json"),
                 "--query", "no_such_shape", "--no-progress"]) == 2
    assert "no_such_shape" in capsys.readouterr().err
    # A dataset whose shapes carry no part labels: voting cannot work, and says so.
    import csv

    unlabelled = tmp_path / "unlabelled"
    unlabelled.mkdir()
    rows = list(csv.DictReader(open(data / "manifest.csv")))
    for r in rows:
        with np.load(data / r["file"]) as z:
            arrays = {k: z[k] for k in z.files}
        arrays["surface_labels"] = np.full_like(arrays["surface_labels"], -1)
        np.savez(unlabelled / r["file"], **arrays)
    with open(unlabelled / "manifest.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    assert main(["cosegment", "--checkpoint", str(ckpt), "--data", str(unlabelled), "--out",
                 str(tmp_path / "c.json"), "--no-progress"]) == 2
    assert "has part labels" in capsys.readouterr().err


SHIPPED = REPO / "data_samples" / "checkpoints"


@pytest.mark.parametrize("category", ["chair", "airplane", "table"])
def test_shipped_checkpoints(category, tmp_path):
    from fine2coarse.checkpoints import list_checkpoints

    data = REPO / "data_samples" / "shapes"
    found = [c.path for c in (list_checkpoints(SHIPPED) if SHIPPED.is_dir() else [])
             if c.category == category and c.schedule != "constant"]
    if not found or not (data / "manifest.csv").is_file():
        pytest.skip(f"no shipped {category} checkpoint under data_samples/checkpoints with data_samples/shapes")
    ckpt = found[0]
    out = tmp_path / "coseg.json"
    assert main(["cosegment", "--checkpoint", str(ckpt), "--data", str(data), "--out", str(out), "--no-progress"]) == 0
    _check_coseg(out, category)
    assert main(["cluster", "--checkpoint", str(ckpt), "--data", str(data), "--out", str(tmp_path / "c.json"),
                 "--no-progress"]) == 0
    assert json.loads((tmp_path / "c.json").read_text())["k"] == 5
