"""The evaluation grid: cell centres of a res^3 grid over the normalisation cube [-0.5, 0.5]^3.

Shapes normalised to unit bounding-box diagonal with a centred bounding box fit inside this cube
(every extent is at most the diagonal). The paper evaluates IoU on 128^3 cells. Points are ordered
with numpy's indexing='ij' over (x, y, z): point i*res^2 + j*res + k has coordinates (x_i, y_j, z_k).
Occupancy grids are stored bit-packed (np.packbits) in that order.
"""

from __future__ import annotations

import numpy as np

RESOLUTION = 128
EXTENT = 0.5


def cell_centres(resolution: int = RESOLUTION, extent: float = EXTENT) -> np.ndarray:
    """The 1-D cell-centre coordinates, (res,)."""
    step = 2 * extent / resolution
    return -extent + step * (np.arange(resolution) + 0.5)


def grid_points(resolution: int = RESOLUTION, extent: float = EXTENT, dtype=np.float32) -> np.ndarray:
    """All cell centres, (res^3, 3), in 'ij' order."""
    c = cell_centres(resolution, extent)
    return np.stack(np.meshgrid(c, c, c, indexing="ij"), -1).reshape(-1, 3).astype(dtype)


def pack(occupancy: np.ndarray) -> np.ndarray:
    """Bool occupancy (res^3,) or (res, res, res) -> packed uint8 bits."""
    return np.packbits(np.asarray(occupancy, dtype=bool).ravel())


def unpack(packed: np.ndarray, resolution: int = RESOLUTION) -> np.ndarray:
    """Packed bits -> bool (res^3,) in 'ij' order. Fewer bits than res^3 (a truncated grid) raise ValueError."""
    packed = np.asarray(packed, dtype=np.uint8)
    if packed.size * 8 < resolution**3:  # np.unpackbits would pad the missing cells as empty
        raise ValueError(f"packed occupancy of {packed.size} bytes, expected {resolution**3 // 8} (a {resolution}^3 "
                         "grid)")
    return np.unpackbits(packed, count=resolution**3).astype(bool)
