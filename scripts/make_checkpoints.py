"""Train the shipped CPU checkpoints: data_samples/checkpoints/<name>.pt and <name>_fixed_count.pt.

    python scripts/make_checkpoints.py [--train-data SPEC] [--data data_samples/shapes]
                                       [--out data_samples/checkpoints] [--categories chair table airplane human]
                                       [--set key=value ...] [--hold-steps N] [--force] [--summaries]

Each network is the `cpu` preset (fine to coarse) and its `fixed_count` baseline (schedule=constant), trained the
same way in two stages on the procedural variety corpus (TRAIN_DATA, fine2coarse/data/corpus.py): stage 1 is
10000 steps of the preset (TRAIN_SET), stage 2 (HOLD_STEPS) 20000 more with Gamma held at kappa_min (`train --init
STAGE1 --set schedule=constant`). DECISION: two stages, because with schedule_span 0.5 the fine-to-coarse network
spends half of stage 1 above kappa_min; the held steps paid for both networks (evidence: docs/results.md). The
shipped file keeps stage 1's config and records hold_steps in its meta. NETWORK_SET holds per-network overrides
(the start from twice kappa_min where it scored better). About 20-45 min per network on one core. `any` is one
network for every category, trained on the four and the random part assemblies (TRAIN_DATA_BY_CATEGORY).

Runs live in RUNS/<name>/ (default outputs/checkpoint_runs) and resume; a checkpoint is up to date when its config,
training data and stages match (a change to the generators is not seen: rerun with `--force --categories CAT`).
Beside each file: <name>.log.jsonl (both stages), <name>.snapshots.json (the first test shape's cuboids at a few
epochs, for the course) and <name>.summary.json, merged into summary.json: the training time and the abstraction
of the bundled test split (fine2coarse.diagnostics.summarize_abstraction); `--summaries` recomputes them only.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import fine2coarse  # noqa: E402, F401, I001  (before torch: OpenMP threads wait passively, fine2coarse/threads.py)
import torch  # noqa: E402

from fine2coarse.checkpoints import FIXED_COUNT, FIXED_COUNT_SUFFIX, export_checkpoint, load_model, read_checkpoint  # noqa: E402
from fine2coarse.config import CATEGORIES, assigned_keys, preset  # noqa: E402
from fine2coarse.data.corpus import ANY  # noqa: E402
from fine2coarse.data.dataset import ShapeDataset  # noqa: E402
from fine2coarse.diagnostics import summarize_abstraction  # noqa: E402
from fine2coarse.files import atomic_write_text  # noqa: E402
from fine2coarse.snapshots import SnapshotRecorder  # noqa: E402
from fine2coarse.train import train  # noqa: E402

TRAIN_DATA = "procedural:{category}:512:0:cached"  # the shipped recipe (module docstring)
# the class-agnostic pair ("any": the four categories and the random part assemblies, interleaved): 128 shapes of each,
# 640 in all, built once (building and sampling 5 x 512 would cost more CPU than stage 1's steps)
TRAIN_DATA_BY_CATEGORY = {ANY: "procedural:any:640:0:cached"}
TRAIN_SET = ["threads=1", "steps=10000"]
# stage 2: steps with Gamma held at kappa_min after the cpu preset's run (evidence: docs/results.md); 0: none
HOLD_STEPS = 20000
HOLD_SET = ["schedule=constant", "warmup_steps=10"]  # stage 2 is `train --init STAGE1 --set ...` with these
VARIANTS = {"": [], FIXED_COUNT_SUFFIX: [f"schedule={FIXED_COUNT}"]}  # file names: checkpoints.conventional_name
# per shipped network (file stem), after --set (a key --set names stays the user's): the start that scored better
# for that network (docs/results.md): both airplane networks and the fine-to-coarse human network from twice kappa_min;
# the human fixed-count network from twice kappa_min scored lower everywhere, so it keeps the preset's 32
NETWORK_SET = {"airplane": ["kappa_max=14"], "airplane_fixed_count": ["kappa_max=14"], "human": ["kappa_max=14"],
               # DECISION: kappa_min 10 for "any" (an animal or a vehicle has 8-11 parts, a chair 5-7), from twice that
               "any": ["kappa_min=10", "kappa_max=20"], "any_fixed_count": ["kappa_min=10", "kappa_max=20"]}


def recipe_overrides(name: str, user_set: list[str]) -> list[str]:
    """The --set overrides of the shipped network `name` (e.g. human_fixed_count): the user's, then NETWORK_SET's
    keys they do not name."""
    named = assigned_keys(user_set)
    return [*user_set, *(a for a in NETWORK_SET.get(name, []) if assigned_keys([a]).isdisjoint(named))]


def data_category(category: str) -> str | None:
    """The category of --data's shapes a network of `category` is summarised on: "any" covers them all."""
    return None if category == ANY else category


def test_summary(checkpoint: Path, data: Path, category: str) -> dict:
    model, cfg, meta = load_model(checkpoint)
    ds = ShapeDataset(data, split="test", num_points=cfg.num_points, num_volume_points=16, train=False,
                      seed=cfg.seed, category=data_category(category))
    items = [ds[i] for i in range(len(ds))]
    xs = torch.stack([it["surface_points"] for it in items])
    labels = torch.stack([it["surface_labels"] for it in items])
    s = summarize_abstraction(model, xs, labels)
    s["kappa_min"] = cfg.kappa_min_for(category)
    s["test_shapes"] = len(items)
    return s


BUDGET_KEYS = ("epochs", "steps", "warmup_epochs", "warmup_steps")


def training_shapes(train_data, cfg, category: str) -> int:
    """The number of training shapes behind `train_data` (a prepared folder or a procedural corpus spec)."""
    from fine2coarse.train import open_dataset

    return len(open_dataset(cfg, train_data, category, split="train", train=False))


def hold_config(cfg, hold_steps: int):
    """Stage 2's config: `cfg` with Gamma held at kappa_min for `hold_steps` steps (a fine-tuning run, --init)."""
    return cfg.override(HOLD_SET + [f"steps={hold_steps}"])


def same_recipe(done: dict, cfg, train_data, category: str, hold_steps: int = 0) -> bool:
    """True when the checkpoint `done` was trained with `cfg` to its end: the same config apart from how the
    budget is written (epochs or steps), the same training data, the same epochs and warm-up on it, and the same
    stage 2 (`hold_steps`; a file without the entry had none)."""
    from fine2coarse.config import Config
    from fine2coarse.train import plan_budget

    saved = Config.from_dict(done["config"])
    a, b = saved.to_dict(), cfg.to_dict()
    if any(a[k] != b[k] for k in a if k not in BUDGET_KEYS):
        return False
    meta = done.get("meta", {})
    if meta.get("train_data", None) not in (None, str(train_data)) or meta.get("hold_steps", 0) != hold_steps:
        return False
    n = training_shapes(train_data, cfg, category)
    mine, theirs = plan_budget(cfg, n), plan_budget(saved, n)
    epochs = mine.epochs + (plan_budget(hold_config(cfg, hold_steps), n).epochs if hold_steps else 0)
    return mine[:4] == theirs[:4] and done.get("epoch") == epochs


def hold_stage(cfg, run: Path, stage1: Path, train_data, category: str, hold_steps: int, force: bool) -> dict:
    """Stage 2: fine-tune the exported stage-1 checkpoint `stage1` with Gamma held at kappa_min for `hold_steps`
    steps in RUN = `run` (resumes). -> the checkpoint to ship: stage 2's weights under stage 1's config (the
    schedule that made the abstraction; its tail at kappa_min is only longer), epochs of both stages added,
    meta["hold_steps"]; the stage-2 log records are appended to stage 1's log with their epochs shifted."""
    from fine2coarse.files import read_jsonl

    if force and run.exists():
        shutil.rmtree(run)
    resume = (run / "checkpoint.pt").is_file()
    print(f"  stage 2: {hold_steps} steps with Gamma held at kappa_min in {run}")
    try:
        train(hold_config(cfg, hold_steps), run, data=train_data, category=category, resume=resume, init=stage1)
    except ValueError as e:  # a stage 2 of another budget: start it again
        if "differs" not in str(e):
            raise
        shutil.rmtree(run)
        train(hold_config(cfg, hold_steps), run, data=train_data, category=category, init=stage1)
    first, second = read_checkpoint(stage1), read_checkpoint(run / "checkpoint.pt")
    epochs = first["epoch"] + second["epoch"]
    m1, m2 = first.get("meta", {}), second.get("meta", {})
    meta = {**m1, "epoch": epochs, "epochs": epochs, "hold_steps": hold_steps, "hold_epochs": second["epoch"],
            "total_steps": m1.get("total_steps", 0) + m2.get("total_steps", 0)}
    shipped = {**second, "config": first["config"], "epoch": epochs, "meta": meta}
    # phi = 1 in stage 2: Gamma(phi) has reached kappa_min and stays there
    records = [*read_jsonl(stage1.with_suffix(".log.jsonl")),
               *({**r, "epoch": r["epoch"] + first["epoch"], "phi": 1.0, "stage": "hold"}
                 for r in read_jsonl(run / "log.jsonl"))]
    atomic_write_text(run / "shipped.log.jsonl", "".join(json.dumps(r) + "\n" for r in records))
    return shipped


SNAPSHOTS = 7  # epochs at which the first test shape's cuboids are recorded (evenly spread, the last included)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", default=str(ROOT / "data_samples" / "shapes"))
    p.add_argument("--train-data", default=TRAIN_DATA, metavar="SPEC",
                   help="what to train on, '{category}' filled in (default: %(default)s, the variety corpus of "
                        "data/corpus.py; 'bundled' = --data's training split). --data gives the test split the "
                        "summaries and snapshots are taken on")
    p.add_argument("--out", default=str(ROOT / "data_samples" / "checkpoints"))
    p.add_argument("--runs", default=str(ROOT / "outputs" / "checkpoint_runs"), help="training run folders")
    p.add_argument("--categories", nargs="*", default=[*CATEGORIES, ANY],
                   help="networks to make (default: %(default)s; 'any': one network for every category)")
    p.add_argument("--variants", nargs="*", default=list(VARIANTS), choices=list(VARIANTS),
                   help="'' (fine to coarse) and/or '_fixed_count'")
    p.add_argument("--set", nargs="*", default=TRAIN_SET, metavar="KEY=VALUE",
                   help="overrides of the cpu preset (default: %(default)s), then NETWORK_SET's for the network")
    p.add_argument("--hold-steps", type=int, default=HOLD_STEPS, metavar="N",
                   help="stage 2: N steps with Gamma held at kappa_min after the cpu preset's run, every category "
                        "(default: %(default)s; 0: none)")
    p.add_argument("--force", action="store_true", help="retrain even when an up-to-date checkpoint exists")
    p.add_argument("--summaries", action="store_true",
                   help="only recompute the test-split summaries of the shipped checkpoints (no training)")
    args = p.parse_args(argv)
    data, out, runs = Path(args.data), Path(args.out), Path(args.runs)
    out.mkdir(parents=True, exist_ok=True)
    for category in args.categories:
        for suffix in args.variants:
            name = f"{category}{suffix}"
            cfg = preset("cpu").override(recipe_overrides(name, args.set) + VARIANTS[suffix])
            hold_steps = args.hold_steps
            target = out / f"{name}.pt"
            spec = TRAIN_DATA_BY_CATEGORY.get(category, args.train_data) if args.train_data == TRAIN_DATA else (
                args.train_data)
            train_data = data if args.train_data == "bundled" else spec.format(category=category)
            if args.summaries:
                if not target.is_file():
                    print(f"{name}: no checkpoint {target}; skipped")
                    continue
                old = out / f"{name}.summary.json"
                kept = ({k: v for k, v in json.loads(old.read_text()).items() if k in TRAINING_KEYS}
                        if old.is_file() else {})
                s = {**test_summary(target, data, category), **kept}
                write_summary(out, name, s)
                report(name, s, target)
                continue
            if target.is_file() and not args.force:
                done = read_checkpoint(target)
                if same_recipe(done, cfg, train_data, category, hold_steps):
                    print(f"{name}: up to date ({target})")
                    continue
            run = runs / name
            stage1 = run / "stage1.pt"  # with --hold-steps: stage 1's export (kept, so stage 2 alone can rerun)
            t0 = time.perf_counter()
            if hold_steps and stage1.is_file() and not args.force and same_recipe(
                    read_checkpoint(stage1), cfg, train_data, category):
                print(f"{name}: stage 1 done ({stage1})")
            else:
                train_stage1(cfg, run, data, train_data, category, suffix, args.force)
            # float16 weights: the shipped files stay small (data_samples/ holds eight)
            meta = {"train_data": str(train_data)}
            if hold_steps:
                if not stage1.is_file() or (run / "checkpoint.pt").is_file():
                    export_checkpoint(read_checkpoint(run / "checkpoint.pt"), stage1, meta)
                    shutil.copyfile(run / "log.jsonl", stage1.with_suffix(".log.jsonl"))
                hold = runs / f"{name}_hold"
                export_checkpoint(hold_stage(cfg, hold, stage1, train_data, category, hold_steps, args.force),
                                  target, meta)
                shutil.copyfile(hold / "shipped.log.jsonl", out / f"{name}.log.jsonl")
            else:
                export_checkpoint(read_checkpoint(run / "checkpoint.pt"), target, meta)
                shutil.copyfile(run / "log.jsonl", out / f"{name}.log.jsonl")
            seconds = time.perf_counter() - t0
            shutil.copyfile(run / "snapshots.json", out / f"{name}.snapshots.json")
            s = test_summary(target, data, category)
            s.update(train_seconds_this_call=round(seconds, 1), threads=torch.get_num_threads(),
                     train_data=str(train_data), steps=cfg.steps, hold_steps=hold_steps,
                     file_mb=round(target.stat().st_size / 2**20, 2),
                     log_train_seconds=round(sum(json.loads(x)["seconds"]
                                                 for x in (out / f"{name}.log.jsonl").read_text().splitlines()), 1))
            write_summary(out, name, s)
            report(name, s, target)
    return 0


def train_stage1(cfg, run: Path, data: Path, train_data, category: str, suffix: str, force: bool) -> None:
    """The cpu preset's run in RUN = `run` (resumes; a run of another config starts again), recording the
    snapshots of the first test shape of `data`."""
    resume = (run / "checkpoint.pt").is_file() and not force
    if force and run.exists():
        shutil.rmtree(run)
    print(f"{run.name}: training the cpu preset{' ' + ' '.join(VARIANTS[suffix]) if suffix else ''} in {run}")
    run.mkdir(parents=True, exist_ok=True)
    n_train = training_shapes(train_data, cfg, category)
    snaps = SnapshotRecorder.first_test_shape(run / "snapshots.json", data, cfg, data_category(category), SNAPSHOTS,
                                              resume, train_shapes=n_train)
    try:
        train(cfg, run, data=train_data, category=category, resume=resume, on_epoch_end=snaps)
    except ValueError as e:
        if "differs" not in str(e):
            raise
        shutil.rmtree(run)
        run.mkdir(parents=True)
        snaps = SnapshotRecorder.first_test_shape(run / "snapshots.json", data, cfg, data_category(category),
                                                  SNAPSHOTS, train_shapes=n_train)
        train(cfg, run, data=train_data, category=category, on_epoch_end=snaps)


TRAINING_KEYS = ("train_seconds_this_call", "threads", "file_mb", "log_train_seconds", "train_data", "steps",
                 "hold_steps")


def write_summary(out: Path, name: str, s: dict) -> None:
    """One file per checkpoint, merged into summary.json (several copies of this script may run at once)."""
    atomic_write_text(out / f"{name}.summary.json", json.dumps(s, indent=1) + "\n")
    summary = {f.name[: -len(".summary.json")]: json.loads(f.read_text()) for f in sorted(out.glob("*.summary.json"))}
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=1) + "\n")


def report(name: str, s: dict, target: Path) -> None:
    print(f"{name}: {s['mean_cuboids']:.2f} cuboids on the test split (kappa_min {s['kappa_min']}), "
          f"{s['mean_covering']:.2f} covering points, {s['empty']} empty, {s['thin']} thin, "
          f"{s['degenerate']} degenerate, "
          f"purity {s.get('purity', float('nan')):.2f}, {s.get('log_train_seconds', float('nan')):.0f} s of training "
          f"-> {target}")


if __name__ == "__main__":
    sys.exit(main())
