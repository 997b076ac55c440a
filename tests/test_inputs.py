"""One mesh -> samples path (fine2coarse/inputs.py): a raw mesh given to `abstract` is read, cleaned, normalised and
its X_S sampled exactly as `prepare` stores it, so `abstract MESH` and `abstract` on the prepared dataset give the same
network cuboids; X_V (refinement) is another draw uniform inside; and the cuboids carry their frame back to the mesh."""

import json
from pathlib import Path

import numpy as np
import pytest

from fine2coarse.cli import main
from fine2coarse.cuboids import CuboidSet
from fine2coarse.data.export import write_mesh
from fine2coarse.data.generators import generate_shape
from fine2coarse.data.prepare import prepare
from fine2coarse.inputs import list_inputs

SAMPLES = Path(__file__).resolve().parents[1] / "data_samples"


@pytest.fixture(scope="module")
def meshes(tmp_path_factory):
    """Two procedural chairs as mesh files in a folder (one nested, one in millimetres off the origin), and the
    dataset `prepare` makes of that folder with its default settings."""
    root = tmp_path_factory.mktemp("inputs")
    folder = root / "meshes"
    a, b = generate_shape("chair", 3, 0), generate_shape("chair", 3, 1)
    write_mesh(folder / "chair_a.ply", a.vertices, a.faces)
    write_mesh(folder / "sub" / "chair_b.obj", np.asarray(b.vertices) * 1000.0 + [250.0, -40.0, 7.0], b.faces)
    summary = prepare(folder, root / "prepared", progress=False)
    assert summary.ok == 2
    return folder, root / "prepared"


def test_a_mesh_gives_the_samples_and_frame_prepare_stores(meshes):
    from fine2coarse.data.dataset import PreparedDataset

    folder, prepared = meshes
    ds = PreparedDataset(prepared)
    stored = {str(Path(r["file"]).with_suffix("")): ds.load(r) for r in ds.records()}
    raw = dict(list_inputs(folder, volume_points=True))
    assert sorted(raw) == sorted(stored) == ["chair_a", "sub/chair_b"]  # named as prepare names the files
    for name, load in raw.items():
        got, want = load(), stored[name]
        for key in ("surface_points", "center", "up_rotation"):
            np.testing.assert_array_equal(got[key], want[key], err_msg=f"{name}: {key}")
        assert got["scale"] == float(want["scale"])
        # X_V: as many points as prepare stores, inside the normalised mesh (the same winding-number test),
        # uniform inside like prepare's: the two draws have the same centroid up to sampling noise
        mesh = ds.load(next(r for r in ds.records() if str(Path(r["file"]).with_suffix("")) == name))
        x_v = np.asarray(got["volume_points"], np.float64)
        assert x_v.shape == want["volume_points"].shape
        assert not np.array_equal(x_v, want["volume_points"])
        # inside up to the storage rounding (2^-precision_bits), which moves prepare's own X_V out at the same rate
        assert inside_normalised(folder, name, x_v).mean() >= 0.999
        spread = want["volume_points"].std(0) / np.sqrt(len(x_v))
        assert np.all(np.abs(x_v.mean(0) - want["volume_points"].mean(0)) < 6 * spread + 1e-3), mesh["source"]
    # without refinement no X_V is drawn, and X_S stays the same (it is drawn first)
    got = dict(list_inputs(folder))["sub/chair_b"]()
    np.testing.assert_array_equal(got["surface_points"], stored["sub/chair_b"]["surface_points"])
    assert len(got["volume_points"]) == 0


def inside_normalised(folder: Path, name: str, points: np.ndarray) -> np.ndarray:
    """Whether points of the normalised frame lie inside the mesh folder/name.* brought into that frame."""
    from fine2coarse.data.inside import inside
    from fine2coarse.data.io import load_mesh
    from fine2coarse.data.normalize import apply_normalization, clean_mesh, normalization

    raw = load_mesh(next(folder.glob(f"{name}.*")))
    V = np.asarray(raw.vertices, np.float64)
    frame = normalization(V, "y")  # of the raw vertices, as prepare_arrays does
    V, F, _ = clean_mesh(V, np.asarray(raw.faces))
    return inside(apply_normalization(V, *frame), F, points)


def test_abstract_on_a_mesh_and_on_its_prepared_shape_agree(meshes, tmp_path, capsys):
    folder, prepared = meshes
    ckpt = SAMPLES / "checkpoints" / "chair.pt"
    common = ["--checkpoint", str(ckpt), "--no-progress", "--format", "json"]
    assert main(["abstract", str(folder), "--out", str(tmp_path / "mesh"), *common]) == 0
    assert main(["abstract", str(prepared), "--out", str(tmp_path / "prepared"), *common]) == 0
    for name in ("chair_a", "sub/chair_b"):
        a = CuboidSet.load_json(tmp_path / "mesh" / f"{name}.json")
        b = CuboidSet.load_json(tmp_path / "prepared" / f"{name}.json")
        assert len(a) > 0 and a.index.tolist() == b.index.tolist() and a.ancestors == b.ancestors
        for key in ("rotation", "translation", "half_size", "existence", "center", "up_rotation"):
            np.testing.assert_array_equal(getattr(a, key), getattr(b, key), err_msg=f"{name}: {key}")
        assert a.scale == b.scale
    # --frame original: the cuboids go back onto the mesh in millimetres, corners inside its (slightly enlarged) box
    assert main(["abstract", str(folder / "sub" / "chair_b.obj"), "--out", str(tmp_path / "orig"),
                 "--frame", "original", *common]) == 0
    d = json.loads((tmp_path / "orig" / "chair_b.json").read_text())
    orig = CuboidSet.from_dict(d)
    assert orig.scale == 1.0 and not orig.center.any()
    lo = np.asarray(generate_shape("chair", 3, 1).vertices).min(0) * 1000.0 + [250.0, -40.0, 7.0]
    hi = np.asarray(generate_shape("chair", 3, 1).vertices).max(0) * 1000.0 + [250.0, -40.0, 7.0]
    assert np.all(orig.translation > lo - 0.1 * (hi - lo)) and np.all(orig.translation < hi + 0.1 * (hi - lo))
    assert d["input_normalization"]["scale"] == pytest.approx(np.linalg.norm(hi - lo), rel=1e-6)


def test_a_z_up_dataset_writes_its_cuboids_back_in_the_z_up_frame(meshes, tmp_path):
    """A dataset prepared with --up z: the cuboids carry R_up, and --frame original undoes it on its own."""
    from fine2coarse.data.normalize import invert_normalization
    from fine2coarse.data.prepare import PrepareSettings
    from fine2coarse.geometry import corners

    folder, _ = meshes
    zup = tmp_path / "zup"
    assert prepare(folder / "chair_a.ply", zup, PrepareSettings(up="z", occupancy=False, volume_points=0),
                   progress=False).ok == 1
    common = ["--checkpoint", str(SAMPLES / "checkpoints" / "chair.pt"), "--no-progress", "--format", "json"]
    assert main(["abstract", str(zup), "--out", str(tmp_path / "n"), *common]) == 0
    assert main(["abstract", str(zup), "--out", str(tmp_path / "o"), "--frame", "original", *common]) == 0
    norm = CuboidSet.load_json(tmp_path / "n" / "chair_a.json")
    orig = CuboidSet.load_json(tmp_path / "o" / "chair_a.json")
    assert norm.has_up_rotation and not orig.has_up_rotation
    c_norm = corners(*norm.tensors())[0].reshape(-1, 3).numpy()
    c_orig = corners(*orig.tensors())[0].reshape(-1, 3).numpy()
    np.testing.assert_allclose(c_orig, invert_normalization(c_norm, norm.center, norm.scale, norm.up_rotation),
                               atol=1e-9)
