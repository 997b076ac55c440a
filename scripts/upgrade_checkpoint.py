"""Rewrite a training checkpoint of an older fine2coarse (RNG states as numpy objects) so that it loads with
``torch.load(weights_only=True)``, which every fine2coarse command now uses.

    python scripts/upgrade_checkpoint.py RUN/checkpoint.pt

The old file is read weights-only too, with numpy's array reconstruction (`_reconstruct`, `ndarray`,
`dtype`) allowed in addition: those rebuild arrays and run no other code, so a crafted file is refused
here as well. The weights, optimiser, scheduler, config, epoch and meta are copied unchanged; the numpy
and Python RNG states become tensors and lists (fine2coarse.train._rng_state's layout), so
`train --resume` continues bit for bit. The old file is kept as FILE.old.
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

try:  # numpy >= 2
    from numpy._core.multiarray import _reconstruct
except ImportError:  # pragma: no cover - numpy 1.x
    from numpy.core.multiarray import _reconstruct

# What an RNG state of np.random.get_state() pickles to: an array of uint32 keys.
NUMPY_ARRAYS = [_reconstruct, np.ndarray, np.dtype, type(np.dtype(np.uint32))]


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
    args = ap.parse_args(argv)
    try:
        with torch.serialization.safe_globals(NUMPY_ARRAYS):
            ckpt = torch.load(args.checkpoint, map_location="cpu", weights_only=True)
    except Exception as e:  # noqa: BLE001 - a foreign or crafted file
        print(f"upgrade_checkpoint: {args.checkpoint}: not a fine2coarse checkpoint ({str(e).splitlines()[0][:200]})",
              file=sys.stderr)
        return 2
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
