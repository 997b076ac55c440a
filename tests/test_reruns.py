"""Reruns never lose or fake anything: weights-only checkpoints, train --resume/--overwrite, evaluate's per-shape
rows keyed by their settings, abstract and prepare redoing what changed, folder locks, torn JSON lines."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from common import write_prepared
from synthetic_shapes import SyntheticTables

from fine2coarse.checkpoints import read_checkpoint
from fine2coarse.cli import main
from fine2coarse.config import preset
from fine2coarse.files import FolderInUse, FolderLock, atomic_write_text, read_jsonl, temporary_path
from fine2coarse.train import read_log, train

SHIPPED = Path(__file__).resolve().parents[1] / "data_samples" / "checkpoints"


@pytest.fixture(scope="module")
def w(tmp_path_factory):
    root = tmp_path_factory.mktemp("reruns")
    data = write_prepared(root / "data", n_train=4, n_test=3)
    cfg = preset("smoke").replace(epochs=1, kappa_min=3, device="cpu")
    ckpts = []
    for seed in (0, 1):
        run = root / f"run{seed}"
        train(cfg.replace(seed=seed), run, dataset=SyntheticTables(4, cfg.num_points, cfg.num_volume_points),
              category="table", progress=False)
        ckpts.append(run / "checkpoint.pt")
    return root, data, ckpts


# -------------------------------------------------------------------------------------------------
# Checkpoints
@pytest.mark.skipif(not SHIPPED.is_dir(), reason="needs data_samples/checkpoints")
def test_shipped_checkpoints_load_weights_only():
    paths = sorted(SHIPPED.glob("*.pt"))
    assert len(paths) == 10  # four categories and the any network, each with its fixed-count twin
    for p in paths:
        ckpt = torch.load(p, weights_only=True)
        assert {"model", "config", "epoch", "meta"} <= set(ckpt), p
        read_checkpoint(p)


def test_training_checkpoints_load_weights_only_and_restore_the_rng_states(w):
    import random

    _, _, ckpts = w
    ckpt = torch.load(ckpts[0], weights_only=True)  # raised on numpy RNG states before
    from fine2coarse.checkpoints import rng_state, set_rng_state

    np.random.seed(5)
    random.seed(5)
    torch.manual_seed(5)
    state = rng_state()
    a = (np.random.rand(3), random.random(), torch.rand(2))
    set_rng_state(state)
    b = (np.random.rand(3), random.random(), torch.rand(2))
    assert np.array_equal(a[0], b[0]) and a[1] == b[1] and torch.equal(a[2], b[2])
    assert isinstance(ckpt["rng"]["numpy"]["keys"], torch.Tensor) and isinstance(ckpt["rng"]["python"]["state"], list)


# -------------------------------------------------------------------------------------------------
# train
def test_train_refuses_a_finished_run_and_overwrite_replaces_it(w, tmp_path, capsys):
    root, data, _ = w
    run = tmp_path / "run"
    base = ["train", "--config", "smoke", "--data", str(data), "--out", str(run), "--category", "table",
            "--device", "cpu", "--no-progress"]
    assert main([*base, "--set", "epochs=2"]) == 0
    before = (run / "checkpoint.pt").read_bytes()
    assert main([*base, "--set", "epochs=1"]) == 2
    err = capsys.readouterr().err
    assert "already holds a run (checkpoint.pt after 2 epochs)" in err and "--resume" in err and "--overwrite" in err
    assert (run / "checkpoint.pt").read_bytes() == before and len(read_log(run)) == 2
    assert main([*base, "--set", "epochs=1", "--resume", "--overwrite"]) == 2
    assert main([*base, "--set", "epochs=1", "--overwrite"]) == 0
    assert len(read_log(run)) == 1 and read_checkpoint(run / "checkpoint.pt")["epoch"] == 1
    assert not list(run.glob(".fine2coarse.lock"))


def test_a_torn_log_line_is_skipped_and_rewritten_on_resume(tmp_path):
    cfg = preset("smoke").replace(epochs=3, device="cpu")
    train(cfg, tmp_path / "full", dataset=SyntheticTables(4, cfg.num_points, cfg.num_volume_points), progress=False)
    run = tmp_path / "part"
    train(cfg, run, dataset=SyntheticTables(4, cfg.num_points, cfg.num_volume_points), progress=False, stop_after=2)
    log = run / "log.jsonl"
    text = log.read_text()
    log.write_text(text[: len(text) - 40])  # killed while writing the second line
    assert [r["epoch"] for r in read_log(run)] == [0]
    train(cfg, run, dataset=SyntheticTables(4, cfg.num_points, cfg.num_volume_points), progress=False, resume=True)
    full, part = read_log(tmp_path / "full"), read_log(run)
    # epoch 1's line is lost with the kill, the rest continues exactly as the uninterrupted run
    assert [r["epoch"] for r in part] == [0, 2]
    assert [r["loss"] for r in part] == [full[0]["loss"], full[2]["loss"]]
    assert all(json.loads(line) for line in log.read_text().splitlines())


# -------------------------------------------------------------------------------------------------
# evaluate
def _evaluate(ckpt, data, out, *extra):
    assert main(["evaluate", "--checkpoint", str(ckpt), "--data", str(data), "--out", str(out), "--no-progress",
                 *extra]) == 0
    return json.loads(Path(out).read_text())


def test_evaluate_recomputes_for_another_dataset_or_checkpoint_content(w, tmp_path):
    root, data, (ckpt_a, ckpt_b) = w
    out = tmp_path / "m.json"
    first = _evaluate(ckpt_a, data, out)
    # a second dataset with the same manifest (same sources) but other shapes behind two of the names
    other = tmp_path / "other"
    shutil.copytree(data, other)
    files = sorted((other / "table").glob("*.npz"))
    a, b = files[-1].read_bytes(), files[0].read_bytes()
    files[-1].write_bytes(b)
    files[0].write_bytes(a)
    second = _evaluate(ckpt_a, other, out)
    assert second == _evaluate(ckpt_a, other, tmp_path / "fresh.json")  # what a fresh run reports
    assert second != first
    # the checkpoint file replaced by another one of the same size, with the old modification time
    ck = tmp_path / "ck.pt"
    shutil.copy(ckpt_a, ck)
    _evaluate(ck, data, out)
    st = ck.stat()
    shutil.copy(ckpt_b, ck)
    os.utime(ck, ns=(st.st_atime_ns, st.st_mtime_ns))
    assert ck.stat().st_size == st.st_size and ck.stat().st_mtime_ns == st.st_mtime_ns
    third = _evaluate(ck, data, out)
    assert third == _evaluate(ckpt_b, data, tmp_path / "fresh_b.json") and third != first
    # other seed or theta_merge: scored again too
    assert _evaluate(ckpt_a, data, out, "--seed", "3") == _evaluate(ckpt_a, data, tmp_path / "s3.json", "--seed", "3")


def test_evaluate_reports_only_the_shapes_asked_for_and_survives_a_torn_row(w, tmp_path, capsys):
    _, data, (ckpt, _) = w
    out = tmp_path / "m.json"
    full = _evaluate(ckpt, data, out)
    rows_path = out.with_suffix(".per_shape.jsonl")
    assert len(read_jsonl(rows_path)) == 1 + 3
    capsys.readouterr()
    _evaluate(ckpt, data, out, "--limit", "1")
    assert "1 shapes; wrote" in capsys.readouterr().out  # not the 3 rows of the earlier run
    # a kill mid-row: the torn row is dropped and that shape scored again, the others are reused
    _evaluate(ckpt, data, out)
    text = rows_path.read_text()
    rows_path.write_text(text[: len(text) - 25])
    assert _evaluate(ckpt, data, out) == full
    lines = rows_path.read_text().splitlines()
    assert len(lines) == 4 and all(json.loads(x) for x in lines)


def test_per_shape_never_truncates_a_foreign_file(w, tmp_path):
    _, data, (ckpt, _) = w
    notes = tmp_path / "notes.jsonl"
    notes.write_text('{"mine": 1}\n{"mine": 2}\n')
    assert main(["evaluate", "--checkpoint", str(ckpt), "--data", str(data), "--out", str(tmp_path / "m.json"),
                 "--per-shape", str(notes), "--no-progress"]) == 2
    assert notes.read_text() == '{"mine": 1}\n{"mine": 2}\n'


# -------------------------------------------------------------------------------------------------
# abstract
def test_abstract_redoes_what_changed(w, tmp_path, capsys):
    _, data, (ckpt_a, ckpt_b) = w
    out = tmp_path / "cub"
    base = ["abstract", str(data), "--out", str(out), "--split", "test", "--no-progress"]
    assert main([*base, "--checkpoint", str(ckpt_a), "--format", "json"]) == 0
    first = {p: p.read_text() for p in sorted(out.rglob("*.json"))}
    assert len(first) == 3 and not list(out.rglob("*.glb"))
    assert main([*base, "--checkpoint", str(ckpt_a), "--format", "json,glb"]) == 0  # the glb was asked for
    assert len(list(out.rglob("*.glb"))) == 3
    capsys.readouterr()
    assert main([*base, "--checkpoint", str(ckpt_a), "--format", "json,glb"]) == 0
    assert "(3 up to date from an earlier run)" in capsys.readouterr().out
    assert {p: p.read_text() for p in first} == first
    assert main([*base, "--checkpoint", str(ckpt_a), "--format", "json", "--frame", "original"]) == 0
    assert all(json.loads(p.read_text())["frame"] == "original" for p in first)
    assert not list(out.rglob("*.glb"))  # meshes of the old cuboids are gone
    assert main([*base, "--checkpoint", str(ckpt_b), "--format", "json"]) == 0
    sha = [json.loads(p.read_text())["settings"]["checkpoint_sha256"] for p in first]
    from fine2coarse.files import file_hash

    assert set(sha) == {file_hash(ckpt_b)}
    assert main([*base, "--checkpoint", str(ckpt_b), "--format", "json", "--merge-threshold", "0"]) == 0
    assert all(json.loads(p.read_text())["merge_threshold"] is None for p in first)


# -------------------------------------------------------------------------------------------------
# prepare
def _mesh_folder(folder: Path, n: int) -> Path:
    import trimesh

    folder.mkdir(parents=True, exist_ok=True)
    for i in range(n):
        trimesh.creation.box((1, 1 + i, 2)).export(folder / f"box_{i}.ply")
    return folder


def test_prepare_redoes_changed_sources_drops_vanished_ones_and_retries_repaired_files(tmp_path):
    import trimesh

    from fine2coarse.data.prepare import PrepareSettings, prepare

    fast = PrepareSettings(points=128, volume_points=64, occupancy=False)
    src = _mesh_folder(tmp_path / "in", 3)
    (src / "bad.obj").write_text("not a mesh")
    out = tmp_path / "ds"
    s = prepare(src, out, fast, progress=False)
    assert (s.ok, s.skipped, s.reused) == (3, 1, 0)
    before = {p.name: p.read_bytes() for p in out.rglob("*.npz")}
    s = prepare(src, out, fast, progress=False)
    assert (s.ok, s.skipped, s.reused) == (3, 1, 4)
    # change one, remove one, repair the bad one
    trimesh.creation.box((3, 1, 1)).export(src / "box_0.ply")
    (src / "box_2.ply").unlink()
    trimesh.creation.box((1, 1, 1)).export(src / "bad.obj")
    s = prepare(src, out, fast, progress=False)
    assert (s.ok, s.skipped, s.reused) == (3, 0, 1)
    assert (out / "box_0.npz").read_bytes() != before["box_0.npz"]
    assert (out / "box_1.npz").read_bytes() == before["box_1.npz"]
    assert not (out / "box_2.npz").exists() and (out / "bad.npz").is_file()
    from fine2coarse.data.dataset import PreparedDataset

    assert sorted(r["source"] for r in PreparedDataset(out).rows) == ["bad.obj", "box_0.ply", "box_1.ply"]
    # another input folder with the same file names: every shape is redone
    other = _mesh_folder(tmp_path / "other", 2)
    s = prepare(other, out, fast, progress=False)
    assert (s.ok, s.reused) == (2, 0)
    assert sorted(r["source"] for r in PreparedDataset(out).rows) == ["box_0.ply", "box_1.ply"]


def test_prepare_survives_a_torn_journal_line(tmp_path):
    from fine2coarse.data.prepare import PrepareSettings, prepare

    fast = PrepareSettings(points=128, volume_points=64, occupancy=False)
    src = _mesh_folder(tmp_path / "in", 3)
    out = tmp_path / "ds"
    prepare(src, out, fast, progress=False)
    journal = out / "progress.jsonl"
    text = journal.read_text()
    journal.write_text(text[: len(text) - 30])
    s = prepare(src, out, fast, progress=False)
    assert (s.ok, s.reused) == (3, 2)
    assert len(read_jsonl(journal)) == 3 and len(journal.read_text().splitlines()) == 3


# -------------------------------------------------------------------------------------------------
# Locks and temporary names
def test_folder_lock_refuses_a_live_owner_and_takes_over_a_stale_one(tmp_path):
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        folder = tmp_path / "out"
        folder.mkdir()
        lock = folder / ".fine2coarse.lock"
        import socket

        lock.write_text(json.dumps({"pid": sleeper.pid, "host": socket.gethostname(), "command": "train"}))
        with pytest.raises(FolderInUse, match=f"is in use by process {sleeper.pid} \\(train\\)"):
            FolderLock(folder, "prepare").acquire()
    finally:
        sleeper.kill()
        sleeper.wait()
    with FolderLock(folder, "prepare"):  # the owner is gone: a stale lock is taken over
        assert json.loads(lock.read_text())["pid"] == os.getpid()
        with FolderLock(folder, "evaluate"):  # re-entrant in the same process
            pass
        assert lock.exists()
    assert not lock.exists()


def test_a_second_process_stops_at_once(tmp_path):
    repo = Path(__file__).resolve().parents[1]
    folder = tmp_path / "out"
    src = _mesh_folder(tmp_path / "in", 1)
    code = ("import time; from fine2coarse.files import FolderLock\n"
            f"FolderLock({str(folder)!r}, 'prepare').acquire(); print('held', flush=True); time.sleep(60)")
    holder = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True, cwd=repo)
    try:
        assert holder.stdout.readline().strip() == "held"
        r = subprocess.run([sys.executable, "-m", "fine2coarse", "prepare", str(src), "--out", str(folder), "--quiet"],
                           capture_output=True, text=True, cwd=repo, timeout=120)
    finally:
        holder.kill()
        holder.wait()
    assert r.returncode == 1 and "Traceback" not in r.stderr
    assert r.stderr.strip() == (f"fine2coarse prepare: {folder} is in use by process {holder.pid} (prepare); wait for "
                                f"it to finish, or remove {folder / '.fine2coarse.lock'} if that process is gone")
    assert not (folder / "manifest.csv").exists()


def test_temporary_names_are_unique_per_process_and_call(tmp_path):
    a, b = temporary_path(tmp_path / "x.json"), temporary_path(tmp_path / "x.json")
    assert a != b and str(os.getpid()) in a.name
    atomic_write_text(tmp_path / "x.json", "{}")
    assert [p.name for p in tmp_path.iterdir()] == ["x.json"]


def test_an_older_training_checkpoint_is_refused_with_a_hint_and_upgraded_weights_only(w, tmp_path):
    import random
    import runpy

    _, _, (ckpt, _) = w
    old = torch.load(ckpt, weights_only=True)
    old["rng"] = {"torch": torch.get_rng_state(), "numpy": np.random.get_state(), "python": random.getstate()}
    path = tmp_path / "checkpoint.pt"
    torch.save(old, path)
    with pytest.raises(ValueError, match="upgrade_checkpoint.py"):
        read_checkpoint(path)
    upgrade = runpy.run_path(str(Path(__file__).resolve().parents[1] / "scripts" / "upgrade_checkpoint.py"))
    assert upgrade["main"]([str(path)]) == 0
    new = read_checkpoint(path)
    assert np.array_equal(new["rng"]["numpy"]["keys"].numpy(), old["rng"]["numpy"][1])
    assert tuple(new["rng"]["python"]["state"]) == old["rng"]["python"][1]
    assert all(torch.equal(v, new["model"][k]) for k, v in old["model"].items())
    # the upgrade reads weights-only too: a crafted file is refused there as well
    from test_bad_inputs import Evil

    marker = tmp_path / "EXECUTED"
    torch.save({"model": {}, "config": {}, "x": Evil(marker)}, tmp_path / "evil.pt")
    assert upgrade["main"]([str(tmp_path / "evil.pt")]) == 2 and not marker.exists()


def test_symmetry_redoes_a_shape_when_its_settings_differ(w, tmp_path, capsys):
    _, data, (ckpt, _) = w
    out = tmp_path / "sym"
    base = ["symmetry", "--checkpoint", str(ckpt), "--data", str(data), "--split", "test", "--out", str(out)]
    assert main([*base, "--threshold", "1e-9"]) == 0
    files = sorted(out.rglob("*.json"))
    assert len(files) == 3 and all(json.loads(p.read_text())["theta_sym"] == 1e-9 for p in files)
    stamp = [p.stat().st_mtime_ns for p in files]
    assert main([*base, "--threshold", "1e-9"]) == 0
    assert [p.stat().st_mtime_ns for p in files] == stamp  # same settings: resumed, nothing redone
    assert main([*base, "--threshold", "0.5"]) == 0
    assert all(json.loads(p.read_text())["theta_sym"] == 0.5 for p in files)


def test_a_change_of_the_refinement_scores_and_abstracts_again(w, tmp_path, monkeypatch, capsys):
    """Refined rows and files name the refinement's settings (refine.settings()), not only its steps."""
    from fine2coarse import refine

    _, data, (ckpt_a, _) = w
    out = tmp_path / "m.json"
    first = _evaluate(ckpt_a, data, out, "--refine", "5")
    cub = tmp_path / "cub"
    base = ["abstract", str(data), "--out", str(cub), "--split", "test", "--no-progress", "--checkpoint", str(ckpt_a),
            "--format", "json", "--refine", "5"]
    assert main(base) == 0
    monkeypatch.setattr(refine, "POOL_POINTS", 64)
    second = _evaluate(ckpt_a, data, out, "--refine", "5")
    assert second == _evaluate(ckpt_a, data, tmp_path / "fresh.json", "--refine", "5")
    assert second != first
    capsys.readouterr()
    assert main(base) == 0
    assert "up to date" not in capsys.readouterr().out
    pools = {json.loads(p.read_text())["settings"]["refine_settings"]["pool_points"] for p in cub.rglob("*.json")}
    assert pools == {64}


# -------------------------------------------------------------------------------------------------
# Content keys, the done marker, temporaries, full devices, colliding names
def test_evaluate_rescores_a_shape_file_edited_in_place_with_the_same_manifest(w, tmp_path, monkeypatch):
    from fine2coarse import evaluate as ev

    _, data, (ckpt, _) = w
    d = tmp_path / "ds"
    shutil.copytree(data, d)
    out = tmp_path / "m.json"
    _evaluate(ckpt, d, out)
    manifest = (d / "manifest.csv").read_bytes()
    files = sorted((d / "table").glob("*.npz"))
    files[-1].write_bytes(files[0].read_bytes())  # re-prepared from an edited mesh: same name, other shape
    assert (d / "manifest.csv").read_bytes() == manifest
    scored = []
    real = ev.score_shape
    monkeypatch.setattr(ev, "score_shape", lambda shape, *a, **k: (scored.append(shape["source"]),
                                                                    real(shape, *a, **k))[1])
    again = _evaluate(ckpt, d, out)
    assert len(scored) == 1  # only the edited shape; before, its old row was reused
    fresh = _evaluate(ckpt, d, tmp_path / "fresh.json")  # the same, up to the network's batching (1 shape or 3)
    assert _flat(again) == pytest.approx(_flat(fresh), rel=1e-6)


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        out.update(_flat(v, f"{prefix}{k}/") if isinstance(v, dict) else {prefix + k: v})
    return out


def _box_obj(path: Path, top: int = 1) -> Path:
    """A unit box as OBJ text whose top corners sit at y = top (one digit: an edit keeps the file's size)."""
    v = [(x, y * top, z) for x in (0, 1) for y in (0, 1) for z in (0, 1)]
    f = [(1, 2, 4), (1, 4, 3), (5, 7, 8), (5, 8, 6), (1, 5, 6), (1, 6, 2), (3, 4, 8), (3, 8, 7), (1, 3, 7), (1, 7, 5),
         (2, 6, 8), (2, 8, 4)]
    path.write_text("".join(f"v {a} {b} {c}\n" for a, b, c in v) + "".join(f"f {a} {b} {c}\n" for a, b, c in f))
    return path


def test_abstract_redoes_a_mesh_edited_to_the_same_size_and_time(w, tmp_path, capsys):
    _, _, (ckpt, _) = w
    meshes = tmp_path / "meshes"
    meshes.mkdir()
    a, _ = _box_obj(meshes / "a.obj"), _box_obj(meshes / "b.obj")
    base = ["abstract", str(meshes), "--out", str(tmp_path / "o"), "--checkpoint", str(ckpt), "--format", "json",
            "--no-progress"]
    assert main(base) == 0
    st = a.stat()
    _box_obj(a, top=3)
    os.utime(a, ns=(st.st_atime_ns, st.st_mtime_ns))
    assert a.stat().st_size == st.st_size and a.stat().st_mtime_ns == st.st_mtime_ns
    capsys.readouterr()
    assert main(base) == 0
    assert "(1 up to date from an earlier run)" in capsys.readouterr().out


def test_a_kill_while_writing_a_shape_leaves_no_done_marker(w, tmp_path, monkeypatch, capsys):
    """The JSON, which says a shape is done, is removed first and written last: a kill between a shape's files
    never leaves a JSON beside meshes of another run."""
    import trimesh

    from fine2coarse.cuboids import CuboidSet

    _, data, (ckpt_a, ckpt_b) = w
    out = tmp_path / "o"
    base = ["abstract", str(data), "--out", str(out), "--split", "test", "--no-progress", "--format", "json,obj"]
    assert main([*base, "--checkpoint", str(ckpt_a)]) == 0
    real = trimesh.Trimesh.export

    def killed(self, *a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(trimesh.Trimesh, "export", killed)
    assert main([*base, "--checkpoint", str(ckpt_b)]) == 130  # killed at the first shape's mesh
    first = sorted(out.rglob("*.obj"))[0]
    assert not first.with_suffix(".json").exists()  # before: the JSON of ckpt_b beside the mesh of ckpt_a
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    litter = first.with_name(f"{first.name}.f2c-tmp-{gone.pid}-0123abcd")  # a half-written file of a killed run
    litter.write_text("v 0 0")
    monkeypatch.setattr(trimesh.Trimesh, "export", real)
    capsys.readouterr()
    assert main([*base, "--checkpoint", str(ckpt_b)]) == 0
    assert "up to date" not in capsys.readouterr().out
    for obj in sorted(out.rglob("*.obj")):
        assert obj.read_text() == CuboidSet.load_json(obj.with_suffix(".json")).to_trimesh().export(file_type="obj")
    assert not litter.exists()


def test_prepare_removes_only_its_own_stray_temporaries(tmp_path):
    src = _mesh_folder(tmp_path / "in", 1)
    out = tmp_path / "ds"
    (out / "sub").mkdir(parents=True)
    mine = ["notes.tmp", "sub/data.tmp3", "x.json.1234-abcdef01.tmp", "draft.tmp.txt"]
    for name in mine:
        (out / name).write_text("a user's file")
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()  # a writer that died: its temporary file is litter
    litter = out / f"box_0.npz.f2c-tmp-{gone.pid}-0123abcd"
    litter.write_bytes(b"PK partial")
    from fine2coarse.data.prepare import PrepareSettings, prepare

    prepare(src, out, PrepareSettings(points=64, volume_points=16, occupancy=False), progress=False)
    assert all((out / name).read_text() == "a user's file" for name in mine)  # before: the first three were deleted
    assert not litter.exists()


def test_a_full_device_fails_loudly_and_keeps_the_old_file(tmp_path, monkeypatch, capsys):
    import errno

    cfg = tmp_path / "c.yaml"
    assert main(["config", "smoke", "--out", str(cfg)]) == 0
    before = cfg.read_text()

    def full(self, *a, **k):
        raise OSError(errno.ENOSPC, "No space left on device", str(self))

    monkeypatch.setattr(Path, "write_text", full)
    assert main(["config", "cpu", "--out", str(cfg)]) == 2
    monkeypatch.undo()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "No space left on device" in err[0] and err[0].startswith("fine2coarse config: ")
    assert cfg.read_text() == before and [p.name for p in tmp_path.iterdir()] == ["c.yaml"]


def test_meshes_whose_names_would_collide_get_outputs_of_their_own(w, tmp_path):
    from fine2coarse.data.io import discover

    _, _, (ckpt, _) = w
    meshes = tmp_path / "meshes"
    meshes.mkdir()
    import trimesh

    for name, size in (("a.obj", 1), ("a.ply", 2), ("a_ply.obj", 3)):
        trimesh.creation.box((1, size, 1)).export(meshes / name)
    keys = [it.key for it in discover(meshes)]
    assert len(set(keys)) == 3, keys  # before: a.ply became "a_ply", the name of a_ply.obj
    out = tmp_path / "o"
    assert main(["abstract", str(meshes), "--out", str(out), "--checkpoint", str(ckpt), "--format", "json",
                 "--no-progress"]) == 0
    sources = sorted(json.loads(p.read_text())["source"] for p in out.glob("*.json"))
    assert sources == sorted(str(meshes / n) for n in ("a.obj", "a.ply", "a_ply.obj"))
