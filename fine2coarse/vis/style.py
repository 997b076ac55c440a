"""The drawing style of every picture: colours, the point-cloud style, the cuboid-edge style, VTK-safe text.

One style for the whole toolkit, so a cuboid, a point cloud or a part colour looks the same in a notebook, a
command's PNG and the demo report:

- cuboid faces: coloured by global cuboid index (`geometry.index_colors`, the same latent, the same colour);
- cuboid edges: the 12 box edges of each cuboid (not the triangle diagonals), `EDGE_STYLE`;
- point clouds: spheres (`POINT_STYLE`), one colour, or coloured by scalars through a colour map, no scalar bar;
- groups and part labels: the qualitative `PALETTE`, cycled.
"""

from __future__ import annotations

import numpy as np

# A small qualitative palette (RGB 0..1) for groups and part labels; cycled when there are more.
PALETTE = np.array(
    [
        [0.89, 0.10, 0.11], [0.22, 0.49, 0.72], [0.30, 0.69, 0.29], [0.60, 0.31, 0.64], [1.00, 0.50, 0.00],
        [0.65, 0.34, 0.16], [0.97, 0.51, 0.75], [0.10, 0.75, 0.80], [0.74, 0.74, 0.13], [0.40, 0.40, 0.40],
    ]
)
SINGLE = np.array([0.80, 0.80, 0.80])  # a cuboid that belongs to no group (e.g. symmetric to nothing)

# The one edge style: the 12 edges of each cuboid, dark grey.
EDGE_STYLE = {"color": "#333333", "line_width": 1.5}
# Feature angle that keeps a box's 12 edges (faces meet at 90°) and drops the triangle diagonals (0°).
EDGE_FEATURE_ANGLE = 30.0

# The one point-cloud style: spheres, no scalar bar. Sizes are per call (a dense cloud wants small dots).
POINT_STYLE = {"render_points_as_spheres": True, "show_scalar_bar": False}
POINT_SIZE = 5.0
POINT_COLOR = "black"


def palette(i: int) -> np.ndarray:
    """The palette colour (3,) RGB 0..1 of group or label `i` (cycled)."""
    return PALETTE[int(i) % len(PALETTE)]


# VTK's text renderer draws Latin-1 only: Greek letters and subscripts vanish from a title ("Γ = 8" becomes " = 8").
_VTK_NAMES = {"Γ": "Gamma", "γ": "gamma", "κ": "kappa", "θ": "theta", "φ": "phi", "ε": "eps", "λ": "lambda",
              "α": "alpha", "β": "beta", "Δ": "Delta", "→": "->", "≈": "~", "≤": "<=", "≥": ">=", "·": "*"}


def vtk_text(text: str) -> str:
    """`text` with the symbols VTK cannot draw spelled out (Γ -> Gamma, θ -> theta, ...)."""
    for symbol, name in _VTK_NAMES.items():
        text = text.replace(symbol, name)
    return text
