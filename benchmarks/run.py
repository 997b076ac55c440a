"""Run every benchmark (`make bench`): each `benchmarks/bench_<area>.py` exposes `run(quick) -> dict`.

Results are printed and written as JSON (default outputs/bench.json). `--quick` runs small sizes.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import time
from pathlib import Path

HERE = Path(__file__).parent
sys.path.insert(0, str(HERE))  # the benchmarks share benchmarks/timing.py


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="outputs/bench.json")
    ap.add_argument("--quick", action="store_true", help="small sizes, for a smoke run")
    ap.add_argument("--only", nargs="*", help="names of benchmarks to run (e.g. data train)")
    args = ap.parse_args()
    results = {}
    for path in sorted(HERE.glob("bench_*.py")):
        name = path.stem[len("bench_"):]
        if args.only and name not in args.only:
            continue
        spec = importlib.util.spec_from_file_location(path.stem, path)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        t0 = time.perf_counter()
        print(f"== {name}", flush=True)
        results[name] = mod.run(quick=args.quick)
        results[name]["_wall_seconds"] = round(time.perf_counter() - t0, 2)
        print(json.dumps(results[name], indent=1), flush=True)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=1))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
