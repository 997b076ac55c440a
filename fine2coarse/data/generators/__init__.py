"""generators
----------
Procedural part-labelled collections: chair, table, airplane, human.

    >>> from fine2coarse.data.generators import generate_shape
    >>> shape = generate_shape("chair", seed=0, index=3)     # a LabelledShape, y up, front +z
    >>> shape.subtype, shape.part_names
    ('four_legs', ('back', 'seat', 'leg', 'arm'))

Part label ids are stable (the index into `PART_NAMES[category]`):

    chair:    0 back, 1 seat, 2 leg, 3 arm
    table:    0 top, 1 support
    airplane: 0 body, 1 wing, 2 tail, 3 engine
    human:    0 head, 1 torso, 2 arm, 3 leg

Shape `index` of a collection with `seed` is drawn from `numpy.random.default_rng([seed, index])`,
so shape i is the same whatever the collection's size. DECISION: the sub-type is
`SUBTYPES[category][index % k]` (k sub-types), so every collection is balanced across sub-types
and clustering purity can be measured on small collections; all other choices are random.
"""

from __future__ import annotations

import numpy as np

from fine2coarse.data.generators import airplane, chair, human, table
from fine2coarse.data.parts import LabelledShape

MODULES = {"chair": chair, "table": table, "airplane": airplane, "human": human}
CATEGORIES = tuple(MODULES)
PART_NAMES = {name: m.PART_NAMES for name, m in MODULES.items()}
SUBTYPES = {name: m.SUBTYPES for name, m in MODULES.items()}


def generate_shape(category: str, seed: int = 0, index: int = 0, subtype: str | None = None) -> LabelledShape:
    """One procedural shape (in metres, before normalisation) with its per-face part labels."""
    if category not in MODULES:
        raise ValueError(f"unknown category {category!r}; the generators know {list(CATEGORIES)}")
    module = MODULES[category]
    if subtype is None:
        subtype = module.SUBTYPES[index % len(module.SUBTYPES)]
    elif subtype not in module.SUBTYPES:
        raise ValueError(f"{category}: unknown subtype {subtype!r}; expected one of {list(module.SUBTYPES)}")
    rng = np.random.default_rng([int(seed), int(index)])
    assembly, params = module.generate(rng, subtype)
    return assembly.build(category=category, subtype=subtype, seed=int(seed), index=int(index), params=params)


def generate_collection(category: str, count: int, seed: int = 0, start: int = 0):
    """Yield shapes `start .. start + count - 1` of the collection (category, seed)."""
    for i in range(start, start + count):
        yield generate_shape(category, seed, i)
