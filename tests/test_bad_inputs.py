"""Every bad input we know of, through the command line: input -> exit code and a fragment of the one-line
message, never a Python traceback (`fine2coarse.cli.main` in-process, on tiny data built in tmp folders).

Exit codes: 2 bad usage or input, 1 a run that failed (nothing could be prepared, a folder in use), 0 a run
that went on past a bad item (the item is skipped with its reason).
"""

from __future__ import annotations

import json
import math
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
    # checkpoints that are well-formed but mean something else
    n.huge = root / "huge.pt"  # a config whose network would take gigabytes before any weight is compared
    torch.save({**{k: full[k] for k in ("model", "epoch", "meta")}, "config": {**full["config"], "width": 65536}},
               n.huge)
    (root / "with_huge").mkdir()
    shutil.copy(n.infer, root / "with_huge" / "good.pt")
    shutil.copy(n.huge, root / "with_huge" / "huge.pt")
    n.with_huge = root / "with_huge"
    small = {k: full[k] for k in ("model", "config", "epoch", "meta")}
    n.chair = root / "chair.pt"  # a fine-to-coarse chair network
    torch.save({**small, "meta": {**small["meta"], "category": "chair"}}, n.chair)
    n.chair_fixed = root / "chair_fixed.pt"  # a fixed-count chair network
    torch.save({**small, "meta": {**small["meta"], "category": "chair", "network_schedule": "constant"}},
               n.chair_fixed)
    n.three = root / "three.pt"  # a table network that keeps 3 of its 12 latents
    active = torch.zeros_like(small["model"]["active"])
    active[:3] = True
    torch.save({**small, "model": {**small["model"], "active": active}}, n.three)
    # configs that would take memory or time without bounds
    levels = ["a: &a [x, x, x, x, x, x, x, x, x]"] + [
        f"{c}: &{c} [{', '.join([f'*{p}'] * 9)}]" for p, c in zip("abcde", "bcdef")]
    n.bomb = root / "bomb.yaml"  # 9^6 strings from 300 bytes
    n.bomb.write_text("\n".join(levels) + "\nmerge_threshold: *f\n")
    n.deep_yaml = root / "deep.yaml"
    n.deep_yaml.write_text("merge_threshold: " + "[" * 50 + "]" * 50 + "\n")
    n.deep_json = root / "deep.json"
    n.deep_json.write_text('{"merge_threshold": ' + "[" * 100000 + "]" * 100000 + "}")
    n.big_yaml = root / "big.yaml"
    n.big_yaml.write_text("# padding\n" * 200000 + "epochs: 3\n")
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


def _edit_npz(edit, split: str = "test"):
    """A dataset edit: `edit(arrays)` on the first shape file of `split`, saved again under its name."""
    def apply(d: Path) -> None:
        import csv

        with open(d / "manifest.csv", newline="") as f:
            rec = next(r for r in csv.DictReader(f) if r["split"] == split)
        with np.load(d / rec["file"]) as z:
            arrays = {k: z[k] for k in z.files}
        edit(arrays)
        np.savez(d / rec["file"], **arrays)

    return apply


def _nan_point(a: dict) -> None:
    a["surface_points"] = a["surface_points"].copy()
    a["surface_points"][5, 1] = np.nan


def _flat_points(a: dict) -> None:
    a["surface_points"] = a["surface_points"][:, :2].copy()


def _no_points(a: dict) -> None:
    a["surface_points"] = np.zeros((0, 3), np.float32)


def _short_occupancy(a: dict) -> None:
    a["occupancy"] = a["occupancy"][:1000]


def _header_bomb(d: Path) -> None:
    """The first test shape replaced by 200 bytes whose array header declares 12 GB."""
    import csv
    import io
    import zipfile

    with open(d / "manifest.csv", newline="") as f:
        rec = next(r for r in csv.DictReader(f) if r["split"] == "test")
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": "<f4", "fortran_order": False, "shape": (10**9, 3)})
    with zipfile.ZipFile(d / rec["file"], "w") as zf:
        zf.writestr("surface_points.npy", buf.getvalue() + b"\0" * 100)


def _copy(w, t) -> Path:
    return _dataset_with(w, t, lambda d: None)


def _symlink(t: Path, name: str) -> Path:
    (t / "target.json").write_text('{"mine": 1}')
    os.symlink(t / "target.json", t / name)
    return t / name


def _fifo(t: Path) -> Path:
    os.mkfifo(t / "fifo")
    return t / "fifo"


def _run_copy(w, t) -> Path:
    shutil.copytree(w.run, t / "run")
    return t / "run"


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
    ("schedule-epochs-0", lambda w, t: ["schedule", "--epochs", "0"],
     2, ["--epochs", "expected a whole number in [1, 1000000]"]),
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
    # --- inputs are never written ------------------------------------------------------------------
    ("abstract-out-is-input", lambda w, t: ["abstract", "--checkpoint", str(w.infer), str(_copy(w, t)),
                                            "--out", str(t / "edited")], 2, ["edited: is the input INPUT"]),
    ("abstract-out-inside-input", lambda w, t: ["abstract", "--checkpoint", str(w.infer), str(_copy(w, t)),
                                                "--out", str(t / "edited" / "cuboids")],
     2, ["cuboids: lies inside the input INPUT", "expected an output folder apart from the inputs"]),
    ("abstract-out-holds-input", lambda w, t: ["abstract", "--checkpoint", str(w.infer),
                                               str(_copy(w, t) / "table" / "table_0.npz"), "--out", str(t)],
     2, ["holds the input INPUT"]),
    ("prepare-out-is-input", lambda w, t: (shutil.copytree(w.meshes / "zero", t / "m"),
                                           ["prepare", str(t / "m"), "--out", str(t / "m"), "--quiet"])[-1],
     2, ["m: is the input INPUT"]),
    ("symmetry-out-inside-data", lambda w, t: ["symmetry", "--checkpoint", str(w.infer), "--data", str(_copy(w, t)),
                                               "--out", str(t / "edited" / "sym")],
     2, ["lies inside the input --data"]),
    ("train-out-inside-data", lambda w, t: ["train", "--data", str(_copy(w, t)), "--out", str(t / "edited" / "run"),
                                            *SMOKE_TRAIN], 2, ["lies inside the input --data"]),
    ("train-init-inside-out", lambda w, t: ["train", "--data", str(w.data), "--out", str(_run_copy(w, t)),
                                            "--init", str(t / "run" / "checkpoint.pt"), "--overwrite", *SMOKE_TRAIN],
     2, ["holds the input --init"]),
    ("evaluate-out-is-manifest", lambda w, t: ["evaluate", "--checkpoint", str(w.infer), "--data", str(_copy(w, t)),
                                               "--out", str(t / "edited" / "manifest.csv"), "--no-progress"],
     2, ["manifest.csv: lies inside the input --data"]),
    ("manifest-dotdot-reenter", lambda w, t: ["abstract", "--checkpoint", str(w.infer), "--out", str(t / "o"),
                                              str(_dataset_with(w, t, lambda d: _manifest_file(
                                                  d, "../edited/table/table_0.npz")))],
     2, ["row 2", "'../edited/table/table_0.npz' points outside the dataset folder"]),
    ("manifest-two-rows-one-file", lambda w, t: ["evaluate", "--checkpoint", str(w.infer), "--out", str(t / "m.json"),
                                                 "--data", str(_dataset_with(w, t, lambda d: _manifest_file(
                                                     d, "table/table_1.npz")))],
     2, ["rows 2 and 3 both name file 'table/table_1.npz'"]),
    ("manifest-binary", lambda w, t: ["evaluate", "--checkpoint", str(w.infer), "--out", str(t / "m.json"),
                                      "--data", str(_dataset_with(w, t, lambda d: (d / "manifest.csv").write_bytes(
                                          b"source,file\n\xff\xfe\x00bad\n")))],
     2, ["manifest.csv: not a readable manifest (UnicodeDecodeError"]),
    ("checkpoint-meta-a-list", lambda w, t: (torch.save({**torch.load(w.infer, weights_only=True), "meta": [1]},
                                                        t / "meta.pt"),
                                             ["abstract", "--checkpoint", str(t / "meta.pt"), str(w.data),
                                              "--out", str(t / "o")])[-1],
     2, ["meta.pt: not a fine2coarse checkpoint ('meta' is a list)"]),
    ("sidecar-nested-labels", lambda w, t: (shutil.copytree(w.meshes / "triangle", t / "m"),
                                            (t / "m" / "triangle.parts.json").write_text(
                                                '{"format": "fine2coarse-parts/1", "part_names": ["a"], '
                                                '"face_labels": [[0, [0]]]}'),
                                            ["prepare", str(t / "m"), "--out", str(t / "ds"), "--quiet"])[-1],
     1, ["skipped triangle.obj", "triangle.parts.json: 'face_labels' must be a list of whole numbers"]),
    # --- outputs are regular files -----------------------------------------------------------------
    ("evaluate-out-symlink", lambda w, t: ["evaluate", "--checkpoint", str(w.infer), "--data", str(w.data),
                                           "--out", str(_symlink(t, "link.json")), "--no-progress"],
     2, ["--out", "link.json: is a symlink, not a regular file"]),
    ("evaluate-per-shape-symlink", lambda w, t: ["evaluate", "--checkpoint", str(w.infer), "--data", str(w.data),
                                                 "--out", str(t / "m.json"), "--no-progress",
                                                 "--per-shape", str(_symlink(t, "rows.jsonl"))],
     2, ["--per-shape", "rows.jsonl: is a symlink"]),
    ("cosegment-out-fifo", lambda w, t: ["cosegment", "--checkpoint", str(w.infer), "--data", str(w.data),
                                         "--out", str(_fifo(t)), "--no-progress"], 2, ["fifo: is a FIFO"]),
    ("cluster-out-dev-null", lambda w, t: ["cluster", "--checkpoint", str(w.infer), "--data", str(w.data),
                                           "--out", "/dev/null", "--no-progress"], 2, ["/dev/null: is a device"]),
    ("retrieve-out-dev-stdout", lambda w, t: ["retrieve", "--checkpoint", str(w.infer), "--data", str(w.data),
                                              "--out", "/dev/stdout", "--no-progress"],
     2, ["/dev/stdout: is a symlink"]),
    ("config-out-symlink", lambda w, t: ["config", "smoke", "--out", str(_symlink(t, "c.yaml"))],
     2, ["c.yaml: is a symlink"]),
    # --- one bad shape never stops a batch ---------------------------------------------------------
    ("nan-npz-evaluate", lambda w, t: ["evaluate", "--checkpoint", str(w.infer), "--out", str(t / "m.json"),
                                       "--no-progress", "--data", str(_dataset_with(w, t, _edit_npz(_nan_point)))],
     0, ["evaluate: skipped", "table_4.npz: 'surface_points' holds NaN or infinite values (1 of 4096 rows)",
         "1 shapes; wrote"]),
    ("flat-npz-evaluate", lambda w, t: ["evaluate", "--checkpoint", str(w.infer), "--out", str(t / "m.json"),
                                        "--no-progress", "--data", str(_dataset_with(w, t, _edit_npz(_flat_points)))],
     0, ["'surface_points' has shape (4096, 2)", "1 shapes; wrote"]),
    ("short-occupancy-evaluate", lambda w, t: ["evaluate", "--checkpoint", str(w.infer), "--out", str(t / "m.json"),
                                               "--no-progress",
                                               "--data", str(_dataset_with(w, t, _edit_npz(_short_occupancy)))],
     0, ["'occupancy' has shape (1000,)", "1 shapes; wrote"]),
    ("npz-header-bomb-evaluate", lambda w, t: ["evaluate", "--checkpoint", str(w.infer), "--out", str(t / "m.json"),
                                               "--no-progress", "--data", str(_dataset_with(w, t, _header_bomb))],
     0, ["table_4.npz: not a readable shape file (ValueError: its arrays declare 12000000000 bytes",
         "1 shapes; wrote"]),
    ("nan-npz-cosegment", lambda w, t: ["cosegment", "--checkpoint", str(w.infer), "--out", str(t / "c.json"),
                                        "--no-progress", "--data", str(_dataset_with(w, t, _edit_npz(_nan_point)))],
     0, ["skipped", "'surface_points' holds NaN", "wrote"]),
    ("empty-npz-retrieve", lambda w, t: ["retrieve", "--checkpoint", str(w.infer), "--out", str(t / "r.json"),
                                         "--top-k", "2",
                                         "--no-progress", "--data", str(_dataset_with(w, t, _edit_npz(_no_points)))],
     0, ["retrieve: skipped", "'surface_points' is empty", "wrote"]),
    ("flat-npz-cluster", lambda w, t: ["cluster", "--checkpoint", str(w.infer), "--out", str(t / "c.json"), "--k", "2",
                                       "--no-progress", "--data", str(_dataset_with(w, t, _edit_npz(_flat_points)))],
     0, ["cluster: skipped", "has shape (4096, 2)", "wrote"]),
    ("nan-npz-train", lambda w, t: ["train", "--out", str(t / "r"), *SMOKE_TRAIN,
                                    "--data", str(_dataset_with(w, t, _edit_npz(_nan_point, "train")))],
     2, ["table_0.npz: 'surface_points' holds NaN"]),
    # --- bounded work ------------------------------------------------------------------------------
    ("refine-1e23", lambda w, t: ["abstract", "--checkpoint", str(w.infer), str(w.data), "--out", str(t / "o"),
                                  "--refine", "100000000000000000000000"],
     2, ["--refine", "expected a whole number in [0, 10000]"]),
    ("seed-negative", lambda w, t: ["evaluate", "--checkpoint", str(w.infer), "--data", str(w.data), "--seed", "-1"],
     2, ["--seed", "expected a whole number in [0, 4294967295]"]),
    ("prepare-points-1e8", lambda w, t: ["prepare", str(w.meshes / "zero"), "--out", str(t / "ds"),
                                         "--points", "100000000"],
     2, ["--points", "expected a whole number in [1, 1048576]"]),
    ("generate-count-1e9", lambda w, t: ["generate", "--category", "chair", "--count", "1000000000",
                                         "--out", str(t / "g")],
     2, ["--count 1000000000: expected at most 100000 shapes per category"]),
    ("snapshots-1e9", lambda w, t: ["train", "--data", str(w.data), "--out", str(t / "r"), *SMOKE_TRAIN,
                                    "--snapshots", "1000000000"], 2, ["--snapshots must be >= 0 and at most 10000"]),
    ("set-width-65536", lambda w, t: ["config", "smoke", "--set", "width=65536"],
     2, ["'width' = 65536 is out of range [8, 1024]"]),
    ("set-kappa-max-5e7", lambda w, t: ["config", "smoke", "--set", "kappa_max=50000000"],
     2, ["'kappa_max' = 50000000 is out of range [1, 256]"]),
    ("checkpoint-width-65536", lambda w, t: ["abstract", "--checkpoint", str(w.huge), str(w.data),
                                             "--out", str(t / "o")],
     2, ["huge.pt (config): config key 'width' = 65536 is out of range"]),
    ("checkpoint-folder-with-a-huge-one", lambda w, t: ["evaluate", "--checkpoint", str(w.with_huge), "--data",
                                                        str(w.data), "--out", str(t / "m.json"), "--no-progress"],
     0, ["skipped", "huge.pt (config): config key 'width'", "2 shapes; wrote"]),
    ("yaml-alias-bomb", lambda w, t: ["config", str(w.bomb)], 2, ["bomb.yaml: YAML anchor or alias at line 1"]),
    ("yaml-deep", lambda w, t: ["config", str(w.deep_yaml)], 2, ["deep.yaml: nested deeper than 8 levels"]),
    ("json-deep", lambda w, t: ["config", str(w.deep_json)], 2, ["deep.json: nested deeper than 8 levels"]),
    ("config-2mb", lambda w, t: ["config", str(w.big_yaml)],
     2, ["big.yaml: 2000010 bytes, expected a config file of at most 1048576 bytes"]),
    ("set-long-value", lambda w, t: ["config", "smoke", "--set", "schedule=" + "x" * 100000],
     2, ["'schedule' = 'xxxx", "xxx...xxx", "xxxx': allowed values are"]),
    # --- consistent meanings -----------------------------------------------------------------------
    ("fixed-count-is-fine-to-coarse", lambda w, t: ["evaluate", "--checkpoint", str(w.infer), "--data", str(w.data),
                                                    "--fixed-count", str(w.infer), "--out", str(t / "m.json")],
     2, ["--fixed-count", "a network trained with schedule 'half-cos', expected a fixed-count one"]),
    ("fixed-count-other-category", lambda w, t: ["evaluate", "--checkpoint", str(w.infer), "--data", str(w.data),
                                                 "--fixed-count", str(w.chair_fixed), "--out", str(t / "m.json")],
     2, ["chair_fixed.pt: trained on 'chair', the shapes scored are of ['table']"]),
    ("init-kappa-min-above-active", lambda w, t: ["train", "--data", str(w.data), "--out", str(t / "r"),
                                                  "--init", str(w.three), *SMOKE_TRAIN, "--set", "kappa_min=5"],
     2, ["--init", "three.pt: keeps 3 active cuboid latents, kappa_min is 5"]),
    ("init-other-category", lambda w, t: ["train", "--data", str(w.data), "--out", str(t / "r"), "--category", "table",
                                          "--init", str(w.chair), *SMOKE_TRAIN],
     0, ["chair.pt was trained on chair; fine-tuning it on table", "trained 1 epochs"]),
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


def test_the_table_covers_the_second_round_of_the_issue():
    """Inputs never written, outputs regular files, one bad shape never stops a batch, bounded work, consistent
    meanings: each has its rows above (the content keys and the done marker: tests/test_reruns.py)."""
    ids = {c[0] for c in CASES}
    assert {"abstract-out-is-input", "abstract-out-inside-input", "abstract-out-holds-input", "prepare-out-is-input",
            "train-init-inside-out", "evaluate-out-is-manifest", "manifest-dotdot-reenter", "evaluate-out-symlink",
            "cosegment-out-fifo", "cluster-out-dev-null", "retrieve-out-dev-stdout", "nan-npz-evaluate",
            "flat-npz-evaluate", "short-occupancy-evaluate", "nan-npz-cosegment", "empty-npz-retrieve",
            "flat-npz-cluster", "nan-npz-train", "refine-1e23", "set-width-65536", "set-kappa-max-5e7",
            "checkpoint-width-65536", "checkpoint-folder-with-a-huge-one", "yaml-alias-bomb", "json-deep",
            "config-2mb", "set-long-value", "fixed-count-is-fine-to-coarse", "fixed-count-other-category",
            "init-kappa-min-above-active", "init-other-category"} <= ids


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


def test_a_refused_output_leaves_the_node_and_its_target_alone(w, tmp_path):
    link = _symlink(tmp_path, "link.json")
    assert main(["evaluate", "--checkpoint", str(w.infer), "--data", str(w.data), "--out", str(link),
                 "--no-progress"]) == 2
    assert link.is_symlink() and (tmp_path / "target.json").read_text() == '{"mine": 1}'
    from fine2coarse.files import atomic_write_text

    with pytest.raises(ValueError, match="is a symlink, not a regular file"):  # the library's writes too
        atomic_write_text(link, "{}")
    assert link.is_symlink() and (tmp_path / "target.json").read_text() == '{"mine": 1}'
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.json", "target.json"]


def test_an_input_folder_given_as_out_keeps_its_files(w, tmp_path):
    d = _copy(w, tmp_path)
    before = {p: p.read_bytes() for p in d.rglob("*") if p.is_file()}
    assert main(["abstract", "--checkpoint", str(w.infer), str(d), "--out", str(d), "--no-progress"]) == 2
    assert {p: p.read_bytes() for p in d.rglob("*") if p.is_file()} == before


def test_messages_quoting_huge_values_stay_short(capsys):
    assert main(["config", "smoke", "--set", "schedule=" + "x" * 100000]) == 2
    assert main(["config", "smoke", "--set", "width=" + "9" * 5000]) == 2
    assert main(["config", "smoke", "--set", "no_such_" + "k" * 100000 + "=1"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 3 and all(len(line) < 1100 for line in err), [len(x) for x in err]


def test_merge_threshold_zero_means_no_merging_in_evaluate_as_in_abstract(w, tmp_path):
    out = tmp_path / "m.json"
    assert main(["evaluate", "--checkpoint", str(w.infer), "--data", str(w.data), "--out", str(out),
                 "--merge-threshold", "0", "--no-progress"]) == 0
    table = json.loads(out.read_text())["table"]
    assert table["f2c"] == table["f2c_unmerged"]  # before: every cuboid merged into one box
    assert table["f2c_unmerged"]["num"] > 1
    assert main(["abstract", "--checkpoint", str(w.infer), str(w.data), "--out", str(tmp_path / "o"), "--split",
                 "test", "--merge-threshold", "0", "--format", "json", "--no-progress"]) == 0
    nums = [len(json.loads(p.read_text())["cuboids"]) for p in sorted((tmp_path / "o").rglob("*.json"))]
    assert np.mean(nums) == table["f2c"]["num"]


def test_library_entries_refuse_nan_empty_and_flat_inputs(w, tmp_path):
    from fine2coarse import metrics
    from fine2coarse.abstraction import abstract_points
    from fine2coarse.checkpoints import load_model
    from fine2coarse.cuboids import CuboidSet
    from fine2coarse.geometry import cuboids_minimal_box, minimal_bounding_box, oriented_bounding_box
    from fine2coarse.merge import merge_cuboids

    pts = np.random.default_rng(0).random((50, 3))
    nan = pts.copy()
    nan[3, 2] = np.nan
    for bad, why in ((nan, "NaN"), (np.zeros((0, 3)), "empty"), (pts[:, :2], r"50, 2\), expected")):
        with pytest.raises(ValueError, match=f"minimal_bounding_box: points: .*{why}"):
            minimal_bounding_box(bad)
        with pytest.raises(ValueError, match=f"oriented_bounding_box: points: .*{why}"):
            oriented_bounding_box(torch.as_tensor(bad)[None])
    with pytest.raises(ValueError, match=r"shape \(50, 3\), expected \(B, P, 3\)"):
        oriented_bounding_box(torch.as_tensor(pts))
    r, t, s = torch.tensor([[[1.0, 0, 0, 0]]]), torch.zeros(1, 1, 3), torch.full((1, 1, 3), 0.1)
    with pytest.raises(ValueError, match="with G >= 1"):
        cuboids_minimal_box(r[:, :0], t[:, :0], s[:, :0])
    with pytest.raises(ValueError, match="translation holds NaN"):
        cuboids_minimal_box(r, torch.full((1, 1, 3), math.nan), s)
    model, cfg, _ = load_model(w.infer)
    for bad, why in ((nan, "holds NaN"), (np.zeros((0, 3)), "is empty"), (pts[:, :2], r"shape \(50, 2\)")):
        with pytest.raises(ValueError, match=f"chair_7: surface_points: .*{why}"):
            abstract_points(model, cfg, bad, source="chair_7")
    with pytest.raises(ValueError, match=r"translation has shape \(2, 2\), expected \(2, 3\)"):
        CuboidSet(np.tile([1.0, 0, 0, 0], (2, 1)), np.zeros((2, 2)), np.ones((2, 3)), np.ones(2), np.arange(2))
    with pytest.raises(ValueError, match=r"rotation has shape \(2, 3\), expected \(2, 4\)"):
        CuboidSet(np.zeros((2, 3)), np.zeros((2, 3)), np.ones((2, 3)), np.ones(2), np.arange(2))
    cs = CuboidSet(np.tile([1.0, 0, 0, 0], (2, 1)), [[0, 0, 0], [np.nan, 0, 0]], np.ones((2, 3)), np.ones(2),
                   np.arange(2))
    with pytest.raises(ValueError, match="translation holds NaN or infinite values"):
        cs.save_json(tmp_path / "c.json")
    assert not list(tmp_path.iterdir())  # nothing written, not even a temporary file
    with pytest.raises(ValueError, match="holds values other than 0 and 1"):
        metrics.iou(np.array([0.0, np.nan]), np.array([0.0, 1.0]))
    with pytest.raises(ValueError, match="has no cells"):
        metrics.iou(np.zeros(0, bool), np.zeros(0, bool))
    with pytest.raises(ValueError, match="packed occupancy of 1000 bytes, expected 262144"):
        metrics.cuboid_iou(cs, np.zeros(1000, np.uint8))  # read as IoU 0 before: the missing cells were padded
    many = CuboidSet.from_boxes(np.random.default_rng(0).random((300, 3)) * 0.1, np.full((300, 3), 0.2))
    with pytest.raises(ValueError, match="300 cuboids to merge, expected at most 256"):
        merge_cuboids(many, 1.2, 0.01)  # 164 s before


def test_write_json_writes_null_for_nan(tmp_path):
    from fine2coarse.files import write_json

    write_json(tmp_path / "t.json", {"cd": float("nan"), "iou": np.float64(np.inf), "ok": [1.5, np.float32(2)]})
    assert json.loads((tmp_path / "t.json").read_text()) == {"cd": None, "iou": None, "ok": [1.5, 2.0]}
