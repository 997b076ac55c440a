"""The drawing helpers under their former name: ``fine2coarse.viz`` re-exports `fine2coarse.vis`.

DECISION: notebooks, tests and scripts written as ``from fine2coarse import viz`` keep working; new code imports
`fine2coarse.vis` (one module per concept: style, camera, images, scene, compare, sliders, target_functions,
training). Both names are the same functions, so there is one drawing code path.
"""

from fine2coarse.vis import *  # noqa: F401,F403
from fine2coarse.vis import __all__  # noqa: F401
