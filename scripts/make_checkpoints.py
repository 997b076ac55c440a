"""Train the shipped CPU checkpoints: data_samples/checkpoints/<category>.pt and <category>_fixed_count.pt.

    python scripts/make_checkpoints.py [--train-data SPEC] [--data data_samples/shapes]
                                       [--out data_samples/checkpoints] [--categories chair table airplane human]
                                       [--set key=value ...] [--hold-steps N] [--force]

For every category: the `cpu` preset (fine to coarse, Gamma(phi) from kappa_max to kappa_min) and the
`fixed_count` baseline (the same config with schedule=constant: Gamma = kappa_min from epoch 0), on the
same data for the same steps.

The shipped checkpoints are pre-trained on the procedural variety corpus (TRAIN_DATA: 512 shapes per category built
once and re-sampled every epoch, fine2coarse/data/corpus.py) for 10000 steps (TRAIN_SET, one torch thread), not on
the bundled 32 training shapes: the corpus has the variety of real collections, and a checkpoint trained on it
transfers to real meshes (README, "Real shapes"). Measured, one thread on 2 shared cores: 10-25 min per checkpoint
(15-20 steps per second on a free core once the corpus is built); on the bundled procedural test shapes they score
at least as well as checkpoints trained on the bundled training split.

Stage 2 (HOLD_STEPS, every category): the exported stage-1 checkpoint is
fine-tuned on the same corpus for 20000 more steps with Gamma held at kappa_min (`fine2coarse train --init STAGE1
--set schedule=constant steps=20000 warmup_steps=10`; 21 min on a free core), and the shipped file carries stage
2's weights under stage 1's config (its schedule is what made the abstraction; Gamma(phi) of the cpu preset already
stays at kappa_min for the second half of stage 1, stage 2 makes that tail longer). The fixed-count twin gets the
same stage 2. Why: with schedule_span 0.5 the fine-to-coarse network has 5000 steps at its final count, its twin
10000, and after stage 1 the twin led on the real chairs, airplanes and humans. IoU % on the real development test
splits of docs/real_meshes.md (none trained on; one run each), stage 1 -> stage 1 + 2, chair / airplane / human:
fine-to-coarse 47.1 / 35.3 / 33.0 -> 54.4 / 37.7 / 39.9, fixed-count 51.5 / 37.7 / 39.5 -> 52.3 / 41.8 / 43.1
(k-means boxes at kappa_min: 50.1 / 26.4 / 31.9); on the bundled procedural test shapes fine-to-coarse 58.9 / 62.7
/ 52.9 -> 69.1 / 70.2 / 61.5, fixed-count 60.4 / 64.3 / 64.9 -> 64.6 / 68.0 / 67.8. On all 44 real chairs the
fine-to-coarse chair network went 45.9 -> 53.0 (50.4 half-way through stage 2) and its twin 49.9 -> 53.6 (50.1);
that collection still had three chairs on their sides (docs/real_meshes.md): upright, the shipped pair scores 56.4
and 55.6.
Tables were shipped with stage 1 alone at first (their fine-to-coarse network led the k-means boxes on the 5 real
test tables by 11 points); on all 27 real tables that lead was 3.5 points, and stage 2 took the table networks
from 38.1 -> 41.1 (fine-to-coarse) and 31.8 -> 42.0 (twin) there, from 45.9 -> 50.9 and 33.8 -> 50.8 on the 5 test
tables, and from 59.0 -> 68.5 and 54.1 -> 71.9 on the procedural test tables (`fine2coarse evaluate --split all`).
The human networks were pre-trained again (both stages, both networks, one run each) when the corpus gained
bodies lying down or tipped over (the `lying` and `tilted` sub-types, fine2coarse/data/generators/human_variety.py):
IoU % on every real human f2c 37.7 -> 40.4, twin 38.4 -> 38.8 (k-means boxes at the f2c count 31.8 / 32.2); on
the 8 real test humans 39.9 -> 46.1 and 43.1 -> 43.8 (stage 1 alone: 33.0 -> 41.0 and 39.5 -> 38.2); on the 8
procedural test humans 61.5 -> 61.5 and 67.8 -> 65.5. The table networks were pre-trained again the same way when the
corpus gained low tables with thick tops (the `chunky` sub-type, fine2coarse/data/generators/table_variety.py; the
table numbers above are of the earlier pair): every real table f2c 41.1 -> 49.1, twin 42.0 -> 49.4 (stage 1 alone
44.1 and 45.1); the 5 real test tables 50.9 -> 50.4 and 50.8 -> 45.7 (stage 1 alone 47.5 and 45.3); the 8
procedural test tables 68.5 -> 65.7 and 71.9 -> 65.9 (stage 1 alone 55.7 and 60.1). The chair networks were
pre-trained again the same way when the corpus gained stylised chairs and stools with thick seats (the `chunky`
sub-type, fine2coarse/data/generators/chair_variety.py; the chair numbers above are of the earlier pair): the 9 real
test chairs f2c 54.4 -> 61.3, twin 52.3 -> 60.7 (stage 1 alone 53.2 and 56.4); every real chair 56.4 -> 57.7 and
55.6 -> 59.5; the 8 procedural test chairs 69.1 -> 65.4 and 64.6 -> 63.4 (stage 1 alone 52.4 and 53.3); 44 min per
network with both trained side by side on the 2 cores. The numbers below for humans and chairs are of the earlier
pairs.
Both airplane networks start from kappa_max 14, twice kappa_min, in place of the preset's 32 (NETWORK_SET): from
scratch on the real collections twice kappa_min was the start that paid (README, the seeds table). The
fine-to-coarse network pre-trained that way (both stages, `--set threads=1 steps=10000 kappa_max=14`, one run; 40
min with another training beside it) went on the 4 real test airplanes 37.7 -> 42.5 % (Num 6.25 -> 7), on every
real airplane 35.8 -> 40.3, on the 8 procedural test airplanes 70.2 -> 71.3, after stage 1 alone 35.3 -> 39.8 (real
test) and 62.7 -> 67.8 (procedural), fine-tuned over three seeds 43.0 +- 0.4 -> 44.3 +- 0.5. The twin, whose 32
latents the constant schedule had pruned to 7 within the first 3 of 78 epochs, was then pre-trained from 14 too, so
that the pair differs in its schedule alone: 41.8 -> 42.3 (Num 6.25 -> 7), 38.0 -> 38.3, 68.0 -> 70.8, after stage 1
37.7 -> 41.1 (real test; procedural 67.8, as the fine-to-coarse network), fine-tuned 44.1 +- 1.5 -> 44.1 +- 0.5
(f2c - twin, paired over the seeds, +0.2 +- 0.8, f2c ahead in 2 of 3). The chair network from kappa_max 16 the same
way did not gain (real test chairs 61.3 -> 59.8, every real chair 57.7 -> 57.9, procedural 65.4 -> 63.1, fine-tuned
62.2 -> 61.9) and stays at 32. The fine-to-coarse human network from kappa_max 14 the same way gained (the earlier
network's numbers are the ones above): the 8 real test humans 46.1 -> 47.3, every real human 40.4 -> 42.7 (Num
6.77 -> 6.92; k-means boxes at its count 32.3), the 8 procedural test humans 61.5 -> 67.0, after stage 1 alone 41.0
-> 40.5 (real test) and 58.7 -> 55.6 (procedural), fine-tuned over three seeds 46.8 +- 1.0 -> 48.7 +- 0.3, and its
head got a cuboid of its own (co-segmentation of the procedural humans mAcc 0.646 -> 0.896). Its twin from 14 lost
on each (43.8 -> 41.4, 38.8 -> 37.9, 65.5 -> 62.9, fine-tuned 46.2 +- 0.3 -> 43.5 +- 0.4), so the shipped human twin
stays at 32: each network ships from the start that scored better for it, and the human pair differs in its
kappa_max as well as its schedule (f2c against the better twin: fine-tuned +2.5 +- 0.2, ahead in 3 of 3).
The table pair from 14 (one run each) gained IoU, the fine-to-coarse network with a cuboid more: every real table
f2c 49.1 -> 53.8 (Num 5.3 -> 5.89), twin 49.4 -> 53.0 (4.89); the 5 real test tables 50.4 -> 53.1 (5.4 -> 6), 45.7
-> 50.2 (5); the 8 procedural test tables 65.7 -> 73.5 (5 -> 6), 65.9 -> 70.6 (5); refined 66.5 -> 69.3 at 6
cuboids. Not shipped yet: at 6 cuboids the refined tables pass the paper's Num (5.67), which the shipped table network
meets at 5.2 (README, "Airplanes and humans from twice kappa_min").
Why not longer: 10000 further held steps from the shipped chair and human files (both networks, `train --config cpu
--category CAT --init CAT.pt --data procedural:CAT:512:0:cached --set threads=1 schedule=constant steps=10000
warmup_steps=10`, 14 min each) moved each by at most 1.6 points (the procedural chair twin 3.2) and left the
order as it was: real chairs f2c 54.4 -> 55.3, twin 52.3 -> 52.7; real humans 39.9 -> 40.7, 43.1 -> 43.7;
procedural chairs 69.1 -> 70.7, 64.6 -> 67.8; procedural humans 61.5 -> 61.8, 67.8 -> 68.2.
`--hold-steps N` sets stage 2's steps for every category (0: none); runs live in RUNS/<name>_hold/ and the shipped
log holds both stages (stage 2's records marked "stage": "hold", epochs continued, phi = 1).

The summaries, snapshots and the picture of the training run are taken on the bundled collection (--data). Runs live
in RUNS/<name>/ (default outputs/checkpoint_runs) and resume when interrupted. A checkpoint counts as up to date
when its config, training data spec and stages match; a change to the corpus's generators is not seen, so after one
run with `--force --categories CAT`. Each shipped file holds the model (with its pruning mask), config, epoch and
meta only (no optimizer state: ~1 MB), beside <name>.log.jsonl (the training log). summary.json (merged from the
<name>.summary.json files) records for each checkpoint the training time and the abstraction of the test split
(fine2coarse.diagnostics.summarize_abstraction: mean number of cuboids with gamma > 0.5, of those covering points,
empty / thin / degenerate cuboids, part purity); `--summaries` recomputes them for the shipped checkpoints without
training. <name>.snapshots.json holds the cuboids of the first test shape at a few epochs of the run (from fine to
coarse), for the course notebooks.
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
# stage 2: steps with Gamma held at kappa_min after the cpu preset's run (docstring, with the measurements); 0: none
HOLD_STEPS = 20000
HOLD_SET = ["schedule=constant", "warmup_steps=10"]  # stage 2 is `train --init STAGE1 --set ...` with these
VARIANTS = {"": [], FIXED_COUNT_SUFFIX: [f"schedule={FIXED_COUNT}"]}  # file names: checkpoints.conventional_name
# per shipped network (file stem), after --set (a key --set names stays the user's): the start that scored better
# for that network (docstring): both airplane networks and the fine-to-coarse human network from twice kappa_min;
# the human twin from twice kappa_min scored lower everywhere, so it keeps the preset's 32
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
