"""Started by torchrun from test_train.py: trains the smoke preset on the synthetic tables with DDP (gloo)."""

import sys
from pathlib import Path

import torch.distributed as dist

sys.path.insert(0, str(Path(__file__).parent))

from synthetic_shapes import SyntheticTables  # noqa: E402

from fine2coarse.config import preset  # noqa: E402
from fine2coarse.train import train  # noqa: E402

if __name__ == "__main__":
    out, epochs = sys.argv[1], int(sys.argv[2])
    cfg = preset("smoke").replace(epochs=epochs, device="cpu")
    train(cfg, out, dataset=SyntheticTables(8, cfg.num_points, cfg.num_volume_points), progress=False)
    assert not dist.is_initialized(), "train() tears down the process group it made"
