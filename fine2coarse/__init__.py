"""fine2coarse: learning fine-to-coarse cuboid shape abstraction.

A network looks at a shape's surface point cloud and predicts a set of cuboids. Training starts with
many cuboids (a fine reconstruction) and the target function Gamma(phi) lowers their number until a few
remain (a coarse abstraction) that are consistent across the whole collection.

Core modules (only torch, numpy, scipy and trimesh are needed to import them):
    config      the Config dataclass and its presets (paper, cpu, smoke)
    schedules   the target functions Gamma(phi)
    geometry    cuboids as batched differentiable tensors: sampling, distances, bounding boxes, meshes
    cuboids     CuboidSet, one shape's abstraction, and its JSON format
"""

__version__ = "0.1.0"

# DECISION: before torch loads OpenMP, waiting threads sleep instead of spinning: two trainings side by side on 2
# cores ran tens of times faster (evidence: docs/results.md#threads). A value the user set is kept.
import os as _os
import sys as _sys

TORCH_FIRST = "torch" in _sys.modules  # torch came first: its OpenMP has read the environment already
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from fine2coarse.config import Config, preset  # noqa: E402,F401
from fine2coarse.cuboids import CuboidSet  # noqa: E402,F401
