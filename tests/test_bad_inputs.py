"""Every bad input we know of, through the command line: input -> exit code and a fragment of the one-line
message, never a Python traceback (`fine2coarse.cli.main` in-process, on tiny data built in tmp folders).

Exit codes: 2 bad usage or input, 1 a run that failed (nothing could be prepared, a folder in use), 0 a run
that went on past a bad item (the item is skipped with its reason).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from common import write_prepared
from synthetic_shapes import SyntheticTables

from fine2coarse.cli import main
from fine2coarse.config import preset
from fine2coarse.train import train


class Evil:
    """A pickle that would create a file when unpickled without weights_only."""

    def __init__(self, marker: Path):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


@pytest.fixture(scope="module")
def w(tmp_path_factory):
    """The shared inputs: a prepared dataset, a training run, checkpoints good and bad, bad meshes."""
    root = tmp_path_factory.mktemp("bad_inputs")
    n = SimpleNamespace(root=root)
    n.data = write_prepared(root / "data", n_train=4, n_test=2)
    n.small = write_prepared(root / "small", n_train=2, n_test=1)  # smaller than the smoke batch of 4
    n.train_only = write_prepared(root / "train_only", n_train=2, n_test=0)
    cfg = preset("smoke").replace(epochs=1, kappa_min=3, device="cpu")
    train(cfg, root / "run", dataset=SyntheticTables(4, cfg.num_points, cfg.num_volume_points), category="table",
          progress=False)
    n.run = root / "run"
    full = torch.load(n.run / "checkpoint.pt", weights_only=True)
    n.infer = root / "infer.pt"
    torch.save({k: full[k] for k in ("model", "config", "epoch", "meta")}, n.infer)
    n.marker = root / "EXECUTED"
    n.evil = root / "evil.pt"
    torch.save({"model": {}, "config": {}, "payload": Evil(n.marker)}, n.evil)
    (root / "evil_folder").mkdir()
    shutil.copy(n.evil, root / "evil_folder" / "a.pt")
    n.evil_folder = root / "evil_folder"
    n.truncated = root / "truncated.pt"
    data = n.infer.read_bytes()
    n.truncated.write_bytes(data[: len(data) // 2])
    n.random = root / "random.pt"
    n.random.write_bytes(np.random.default_rng(0).bytes(4096))
    n.a_list = root / "list.pt"
    torch.save([1, 2, 3], n.a_list)
    n.wide = root / "wide.pt"  # the config says width 64, the weights are width 32
    torch.save({**{k: full[k] for k in ("model", "epoch", "meta")}, "config": {**full["config"], "width": 64}}, n.wide)
    # meshes
    n.meshes = root / "meshes"
    n.meshes.mkdir()
    for name, text in {
        "empty.obj": "",
        "nan.obj": "v 0 0 0\nv nan 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n",
        "zero.obj": "v 1 1 1\nv 1 1 1\nv 1 1 1\nf 1 2 3\n",
        "triangle.obj": "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
        "text.obj": "this is a text file, not a mesh\n",
    }.items():
        (n.meshes / name.replace(".obj", "")).mkdir()
        (n.meshes / name.replace(".obj", "") / name).write_text(text)
    (root / "shape.xyz").write_text("0 0 0\n")
    # configs
    n.bad_yaml = root / "bad.yaml"
    n.bad_yaml.write_text("epochs: 3\nwidth: [32\n")
    n.bad_json = root / "bad.json"
    n.bad_json.write_text('{"epochs": 3,, "width": 32}')
    n.nan_yaml = root / "nan.yaml"
    n.nan_yaml.write_text("eps_size: .nan\n")
    n.a_file = root / "a_file"
    n.a_file.write_text("not a folder")
    n.sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(120)"])
    yield n
    n.sleeper.kill()
    n.sleeper.wait()


def _dataset_with(w, tmp_path, edit) -> Path:
    """A copy of the test dataset with `edit(folder)` applied."""
    d = tmp_path / "edited"
    shutil.copytree(w.data, d)
    edit(d)
    return d


def _manifest_file(d: Path, file: str) -> None:
    text = (d / "manifest.csv").read_text().splitlines()
    head = text[0].split(",")
    row = text[1].split(",")
    row[head.index("file")] = file
    text[1] = ",".join(row)
    (d / "manifest.csv").write_text("\n".join(text) + "\n")


def _corrupt_npz(d: Path, split: str = "test") -> None:
    import csv

    with open(d / "manifest.csv", newline="") as f:
        rec = next(r for r in csv.DictReader(f) if r["split"] == split)
    data = (d / rec["file"]).read_bytes()
    (d / rec["file"]).write_bytes(data[: len(data) // 3])


def _locked(w, folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / ".fine2coarse.lock").write_text(json.dumps(
        {"pid": w.sleeper.pid, "host": __import__("socket").gethostname(), "command": "prepare"}))
    return folder


def _read_only_dir(tmp_path) -> str:
    if os.geteuid() == 0:  # root writes through permission bits; /sys refuses everyone
        return "/sys/fine2coarse_out"
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o555)
    return str(d / "out")


SMOKE_TRAIN = ["--config", "smoke", "--set", "epochs=1", "--device", "cpu", "--no-progress"]

# (id, argv builder (w, tmp_path) -> argv, exit code, fragments that the output must hold)
CASES = [
    # --- untrusted files ---------------------------------------------------------------------------
    ("crafted-pickle", lambda w, t: ["abstract", "--checkpoint", str(w.evil), str(w.data), "--out", str(t / "o")],
     2, ["evil.pt: not a fine2coarse checkpoint (refused to unpickle"]),
    ("crafted-pickle-in-folder", lambda w, t: ["evaluate", "--checkpoint", str(w.evil_folder), "--data", str(w.data),
                                               "--out", str(t / "m.json"), "--no-progress"],
     2, ["a.pt: not a fine2coarse checkpoint", "no fine2coarse checkpoints"]),
    ("crafted-pickle-resume", lambda w, t: (shutil.copytree(w.run, t / "run"),
                                            shutil.copy(w.evil, t / "run" / "checkpoint.pt"),
                                            ["train", "--data", str(w.data), "--out", str(t / "run"), "--resume",
                                             *SMOKE_TRAIN])[-1],
     2, ["checkpoint.pt: not a fine2coarse checkpoint ("]),
    ("truncated-checkpoint", lambda w, t: ["abstract", "--checkpoint", str(w.truncated), str(w.data),
                                           "--out", str(t / "o")],
     2, ["truncated.pt: not a fine2coarse checkpoint ("]),
    ("random-checkpoint", lambda w, t: ["abstract", "--checkpoint", str(w.random), str(w.data), "--out", str(t / "o")],
     2, ["random.pt: not a fine2coarse checkpoint ("]),
    ("list-checkpoint", lambda w, t: ["abstract", "--checkpoint", str(w.a_list), str(w.data), "--out", str(t / "o")],
     2, ["list.pt: not a fine2coarse checkpoint (it holds a list"]),
    ("missing-checkpoint", lambda w, t: ["abstract", "--checkpoint", str(t / "none.pt"), str(w.data),
                                         "--out", str(t / "o")],
     2, ["none.pt: no such checkpoint"]),
    ("weights-vs-config", lambda w, t: ["abstract", "--checkpoint", str(w.wide), str(w.data), "--out", str(t / "o")],
     2, ["built for width 64, file has width 32"]),
    ("resume-inference-checkpoint", lambda w, t: (shutil.copytree(w.run, t / "run"),
                                                  shutil.copy(w.infer, t / "run" / "checkpoint.pt"),
                                                  ["train", "--data", str(w.data), "--out", str(t / "run"), "--resume",
                                                   *SMOKE_TRAIN])[-1],
     2, ["holds no optimiser state: it was exported for inference; train a new run or resume RUN/checkpoint.pt"]),
    ("manifest-dotdot", lambda w, t: ["evaluate", "--checkpoint", str(w.infer), "--out", str(t / "m.json"),
                                      "--no-progress", "--data",
                                      str(_dataset_with(w, t, lambda d: _manifest_file(d, "../../secret.npz")))],
     2, ["row 2", "points outside the dataset folder"]),
    ("manifest-absolute", lambda w, t: ["train", "--out", str(t / "r"), *SMOKE_TRAIN,
                                        "--data", str(_dataset_with(w, t, lambda d: _manifest_file(d, "/etc/passwd")))],
     2, ["row 2", "'/etc/passwd' points outside the dataset folder"]),
    ("corrupt-npz-evaluate", lambda w, t: ["evaluate", "--checkpoint", str(w.infer), "--out", str(t / "m.json"),
                                           "--no-progress", "--data", str(_dataset_with(w, t, _corrupt_npz))],
     0, ["skipped", "not a readable shape file", "1 shapes; wrote"]),
    ("corrupt-npz-abstract", lambda w, t: ["abstract", "--checkpoint", str(w.infer), "--out", str(t / "o"),
                                           "--split", "test", "--no-progress", str(_dataset_with(w, t, _corrupt_npz))],
     0, ["abstract: skipped", "not a readable shape file", "abstract: 1 shapes"]),
    ("corrupt-npz-train", lambda w, t: ["train", "--out", str(t / "r"), *SMOKE_TRAIN,
                                        "--data", str(_dataset_with(w, t, lambda d: _corrupt_npz(d, "train")))],
     2, ["not a readable shape file", ".npz"]),
    # --- reruns ------------------------------------------------------------------------------------
    ("train-into-a-run", lambda w, t: (shutil.copytree(w.run, t / "run"),
                                       ["train", "--data", str(w.data), "--out", str(t / "run"), *SMOKE_TRAIN])[-1],
     2, ["already holds a run", "--resume", "--overwrite"]),
    ("per-shape-foreign-file", lambda w, t: ((t / "notes.txt").write_text("my notes\n"),
                                             ["evaluate", "--checkpoint", str(w.infer), "--data", str(w.data),
                                              "--out", str(t / "m.json"), "--per-shape", str(t / "notes.txt"),
                                              "--no-progress"])[-1],
     2, ["notes.txt: exists and is not a per-shape file"]),
    ("folder-in-use", lambda w, t: ["prepare", str(w.meshes / "triangle"), "--out", str(_locked(w, t / "ds")),
                                    "--quiet"],
     1, ["is in use by process", "(prepare)"]),
    # --- one line, never a traceback ---------------------------------------------------------------
    ("out-is-a-file", lambda w, t: ["train", "--data", str(w.data), "--out", str(w.a_file), *SMOKE_TRAIN],
     2, ["--out", "is a file, expected a folder"]),
    ("out-read-only", lambda w, t: ["abstract", "--checkpoint", str(w.infer), str(w.data), "--out", _read_only_dir(t)],
     2, ["--out", "cannot write there"]),
    ("yaml-syntax", lambda w, t: ["config", str(w.bad_yaml)], 2, ["bad.yaml: not valid YAML at line 3, column 1"]),
    ("json-syntax", lambda w, t: ["config", str(w.bad_json)], 2, ["bad.json: not valid JSON at line 1, column 14"]),
    ("yaml-nan", lambda w, t: ["config", str(w.nan_yaml)], 2, ["'eps_size' = nan: expected a finite number"]),
    ("schedule-epochs-0", lambda w, t: ["schedule", "--epochs", "0"], 2, ["--epochs", "expected a whole number in [1, 1000000]"]),
    ("set-nan", lambda w, t: ["config", "cpu", "--set", "eps_size=nan"],
     2, ["'eps_size' = nan: expected a finite number"]),
    ("set-inf", lambda w, t: ["train", "--data", str(w.data), "--out", str(t / "r"), "--config", "smoke",
                              "--set", "lr=inf"],
     2, ["'lr' = inf: expected a finite number"]),
    ("set-dict-nan", lambda w, t: ["config", "cpu", "--set", 'merge_threshold={"chair": NaN}'],
     2, ["'merge_threshold': 'chair' -> nan, expected a finite number >= 0"]),
    ("set-dict-negative", lambda w, t: ["config", "cpu", "--set", 'kappa_min_by_category={"chair": -1}'],
     2, ["'kappa_min_by_category': 'chair' -> -1"]),
    ("option-nan", lambda w, t: ["abstract", "--checkpoint", str(w.infer), str(w.data), "--out", str(t / "o"),
                                 "--merge-threshold", "nan"], 2, ["--merge-threshold", "expected a finite number"]),
    ("option-inf", lambda w, t: ["evaluate", "--checkpoint", str(w.infer), "--data", str(w.data),
                                 "--merge-threshold", "inf"], 2, ["--merge-threshold", "expected a finite number"]),
    ("snapshots-negative", lambda w, t: ["train", "--data", str(w.data), "--out", str(t / "r"), *SMOKE_TRAIN,
                                         "--snapshots", "-1"], 2, ["--snapshots must be >= 0"]),
    # --- the ones that already worked --------------------------------------------------------------
    ("missing-file", lambda w, t: ["abstract", "--checkpoint", str(w.infer), str(t / "no.obj"), "--out", str(t / "o")],
     2, ["no such mesh file"]),
    ("unknown-format", lambda w, t: ["abstract", "--checkpoint", str(w.infer), str(w.root / "shape.xyz"),
                                     "--out", str(t / "o")],
     2, ["shape.xyz: expected a mesh file"]),
    ("empty-mesh", lambda w, t: ["prepare", str(w.meshes / "empty"), "--out", str(t / "ds"), "--quiet"],
     1, ["skipped empty.obj: empty"]),
    ("nan-vertices", lambda w, t: ["prepare", str(w.meshes / "nan"), "--out", str(t / "ds"), "--quiet"],
     1, ["skipped nan.obj: NaN/inf vertex coordinates"]),
    ("zero-area", lambda w, t: ["prepare", str(w.meshes / "zero"), "--out", str(t / "ds"), "--quiet"],
     1, ["skipped zero.obj: zero area"]),
    ("single-triangle", lambda w, t: ["prepare", str(w.meshes / "triangle"), "--out", str(t / "ds"), "--quiet",
                                      "--points", "64", "--volume-points", "8", "--no-occupancy"],
     1, ["skipped triangle.obj: no enclosed volume"]),
    ("text-named-obj", lambda w, t: ["prepare", str(w.meshes / "text"), "--out", str(t / "ds"), "--quiet"],
     1, ["skipped text.obj: empty (no geometry could be read)"]),
    ("text-named-obj-abstract", lambda w, t: ["abstract", "--checkpoint", str(w.infer), str(w.meshes / "text"),
                                              "--out", str(t / "o"), "--no-progress"],
     2, ["abstract: skipped text", "abstract: 0 shapes", "no shape could be abstracted"]),
    ("workers-0", lambda w, t: ["prepare", str(w.meshes / "zero"), "--out", str(t / "ds"), "--workers", "0"],
     2, ["--workers 0: expected at least 1"]),
    ("up-x", lambda w, t: ["prepare", str(w.meshes / "zero"), "--out", str(t / "ds"), "--up", "x"],
     2, ["--up: invalid choice: 'x'"]),
    ("unknown-config-key", lambda w, t: ["config", "cpu", "--set", "no_such_key=1"],
     2, ["unknown config key 'no_such_key'"]),
    ("kappa-min-above-max", lambda w, t: ["config", "smoke", "--set", "kappa_min=20"],
     2, ["kappa_min (20) must not exceed kappa_max (12)"]),
    ("format-xyz", lambda w, t: ["abstract", "--checkpoint", str(w.infer), str(w.data), "--out", str(t / "o"),
                                 "--format", "xyz"],
     2, ["--format 'xyz': expected a comma-separated subset of json,obj,ply,glb"]),
    ("limit-0", lambda w, t: ["evaluate", "--checkpoint", str(w.infer), "--data", str(w.data), "--limit", "0"],
     2, ["--limit 0: expected a positive number"]),
    ("no-test-split", lambda w, t: ["evaluate", "--checkpoint", str(w.infer), "--data", str(w.train_only), "--out",
                                    str(t / "m.json"), "--no-progress"], 2, ["no usable shapes in split 'test'"]),
    ("dataset-smaller-than-batch", lambda w, t: ["train", "--data", str(w.small), "--out", str(t / "r"), *SMOKE_TRAIN],
     0, ["trained 1 epochs"]),
]


@pytest.mark.parametrize("build, code, fragments", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input(w, tmp_path, capsys, monkeypatch, build, code, fragments):
    monkeypatch.chdir(tmp_path)  # a default output (metrics.json) lands in the test's folder
    monkeypatch.delenv("F2C_DEBUG", raising=False)
    argv = build(w, tmp_path)
    rc = main(argv)
    out = capsys.readouterr()
    text = out.out + out.err
    assert rc == code, (argv, text)
    for f in fragments:
        assert f in text, (f, text)
    assert "Traceback" not in text
    if code == 2 and not text.startswith("usage") and "invalid choice" not in text and "argument" not in text:
        # the CLI's own one-line error: "fine2coarse COMMAND: what is wrong, what was expected"
        assert f"fine2coarse {argv[0]}: " in out.err, out.err
    assert not w.marker.exists()  # no checkpoint ever ran code
    locks = list(tmp_path.rglob(".fine2coarse.lock"))  # every command gives its lock back
    assert locks == ([tmp_path / "ds" / ".fine2coarse.lock"] if "in use" in text else []), locks


def test_the_table_covers_every_case_of_the_issue():
    ids = {c[0] for c in CASES}
    assert len(ids) == len(CASES)
    assert {"crafted-pickle", "truncated-checkpoint", "random-checkpoint", "manifest-dotdot", "corrupt-npz-train",
            "train-into-a-run", "per-shape-foreign-file", "folder-in-use", "out-read-only", "out-is-a-file",
            "weights-vs-config", "resume-inference-checkpoint", "yaml-syntax", "json-syntax", "schedule-epochs-0",
            "set-nan", "set-dict-nan", "missing-file", "unknown-format", "empty-mesh", "nan-vertices", "zero-area",
            "single-triangle", "text-named-obj", "workers-0", "up-x", "unknown-config-key", "kappa-min-above-max",
            "format-xyz", "limit-0", "no-test-split", "dataset-smaller-than-batch"} <= ids


def test_a_crafted_pickle_would_run_code_but_is_refused(w):
    """The payload is real: an unsafe load creates the marker file; read_checkpoint refuses it first."""
    from fine2coarse.checkpoints import read_checkpoint

    with pytest.raises(ValueError, match="not a fine2coarse checkpoint"):
        read_checkpoint(w.evil)
    assert not w.marker.exists()
    try:
        torch.load(w.evil, weights_only=False)  # what the loader did before: the payload runs
        assert w.marker.exists()
    finally:
        w.marker.unlink(missing_ok=True)


def test_debug_shows_the_traceback(w, tmp_path, capsys, monkeypatch):
    argv = ["abstract", "--checkpoint", str(w.random), str(w.data), "--out", str(tmp_path / "o")]
    with pytest.raises(ValueError, match="not a fine2coarse checkpoint"):
        main([*argv, "--debug"])
    monkeypatch.setenv("F2C_DEBUG", "1")
    with pytest.raises(ValueError):
        main(argv)
