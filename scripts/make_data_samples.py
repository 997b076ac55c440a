"""Regenerate data_samples/shapes exactly: the four procedural collections, prepared.

    python scripts/make_data_samples.py [--count 40] [--seed 0] [--workers 2]

Generates `count` shapes per category (chair, table, airplane, human) with `fine2coarse generate`'s
generators, writes them as PLY meshes with part-label sidecars into a temporary folder, and prepares
them with `fine2coarse prepare` into data_samples/shapes (one dataset, all categories, a fixed-seed 4:1
train/test split per category). The same script and seed give the same files, byte for byte.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fine2coarse.data.export import write_shape  # noqa: E402
from fine2coarse.data.generators import CATEGORIES, generate_shape  # noqa: E402
from fine2coarse.data.prepare import PrepareSettings, prepare  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--count", type=int, default=40, help="shapes per category (default: 40 -> 32 train / 8 test)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", default=str(ROOT / "data_samples" / "shapes"))
    args = p.parse_args(argv)
    out = Path(args.out)
    with tempfile.TemporaryDirectory() as tmp:
        meshes = Path(tmp) / "meshes"
        for cat in CATEGORIES:
            for i in range(args.count):
                write_shape(generate_shape(cat, args.seed, i), meshes / cat / f"{cat}_{i:04d}.ply")
        staging = Path(tmp) / "shapes"
        summary = prepare(meshes, staging, PrepareSettings(seed=args.seed), workers=args.workers)
        if summary.skipped:
            print("\n".join(summary.lines()), file=sys.stderr)
            return 1
        # the journal (completion order) and the temporary input path are not part of the samples
        (staging / "progress.jsonl").unlink()
        settings = json.loads((staging / "prepare.json").read_text())
        settings["input"] = f"scripts/make_data_samples.py --count {args.count} --seed {args.seed}"
        (staging / "prepare.json").write_text(json.dumps(settings, indent=2) + "\n")
        if out.exists():
            shutil.rmtree(out)
        out.parent.mkdir(parents=True, exist_ok=True)
        shutil.copytree(staging, out)
    size = sum(f.stat().st_size for f in out.rglob("*") if f.is_file())
    print(f"{summary.ok} shapes -> {out} ({size / 2**20:.1f} MiB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
