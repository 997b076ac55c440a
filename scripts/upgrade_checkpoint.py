"""Rewrite a training checkpoint of an older fine2coarse (RNG states as numpy objects) so that it loads with
``torch.load(weights_only=True)``, which every fine2coarse command now uses.

    python scripts/upgrade_checkpoint.py RUN/checkpoint.pt --trust

Loading the old file runs its pickle, which can execute code: pass --trust only for a file you made
yourself. The weights, optimiser, scheduler, config, epoch and meta are copied unchanged; the numpy and
Python RNG states become tensors and lists (fine2coarse.train._rng_state's layout), so `train --resume`
continues bit for bit. The old file is kept as FILE.old.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
import torch  # noqa: E402

from fine2coarse.files import atomic_torch_save  # noqa: E402
from fine2coarse.inference import read_checkpoint  # noqa: E402


def upgrade_rng(rng: dict) -> dict:
    """{"torch", "numpy": np.random.get_state(), "python": random.getstate()} -> tensors and lists."""
    out = dict(rng)
    n = rng.get("numpy")
    if isinstance(n, tuple):
        kind, keys, pos, has_gauss, gauss = n
        out["numpy"] = {"kind": str(kind), "keys": torch.from_numpy(np.asarray(keys, dtype=np.int64)),
                        "pos": int(pos), "has_gauss": int(has_gauss), "cached_gaussian": float(gauss)}
    p = rng.get("python")
    if isinstance(p, tuple):
        version, words, gauss = p
        out["python"] = {"version": int(version), "state": [int(x) for x in words], "gauss": gauss}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoint", type=Path)
    ap.add_argument("--trust", action="store_true", help="I made this file: it may be unpickled")
    args = ap.parse_args(argv)
    if not args.trust:
        print("upgrade_checkpoint: pass --trust to unpickle the old file (only for a file you made yourself)",
              file=sys.stderr)
        return 2
    ckpt = torch.load(args.checkpoint, map_location="cpu", weights_only=False)
    if not isinstance(ckpt, dict) or "model" not in ckpt or "config" not in ckpt:
        print(f"upgrade_checkpoint: {args.checkpoint}: not a fine2coarse checkpoint", file=sys.stderr)
        return 2
    if "rng" in ckpt:
        ckpt["rng"] = upgrade_rng(ckpt["rng"])
    shutil.copyfile(args.checkpoint, args.checkpoint.with_name(args.checkpoint.name + ".old"))
    atomic_torch_save(ckpt, args.checkpoint)
    read_checkpoint(args.checkpoint)  # loads weights-only now
    print(f"upgraded {args.checkpoint} (the old file is {args.checkpoint.name}.old)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
