"""generators
----------
Procedural part-labelled collections: chair, table, airplane, human (and, in the variety corpus only, random
part assemblies: assembly.py).

    >>> from fine2coarse.data.generators import generate_shape
    >>> shape = generate_shape("chair", seed=0, index=3)     # a LabelledMesh, y up, front +z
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

The variety corpus (`generate_variety_shape`, used by `fine2coarse.data.corpus.ProceduralCorpus` and
`fine2coarse generate --variety`) adds many more sub-types per category (``*_variety.py``: armchairs,
sofas, stools, office chairs, ...; oval, tripod and desk tables; propeller planes, gliders, twin
booms, ...; many body shapes and poses) with the same part labels. Its shape `index` of `seed` comes
from `default_rng([seed, index, VARIETY_STREAM])` and its sub-type is `VARIETY_SUBTYPES[category][index
% k]`; the original sub-types are part of it, drawn from that other stream, so the bundled
collections (`generate_shape`) are unchanged.
"""

from __future__ import annotations

import numpy as np

from fine2coarse.data.generators import (
    airplane,
    airplane_variety,
    assembly,
    chair,
    chair_variety,
    human,
    human_variety,
    table,
    table_variety,
)
from fine2coarse.data.parts import LabelledMesh

MODULES = {"chair": chair, "table": table, "airplane": airplane, "human": human}
CATEGORIES = tuple(MODULES)
PART_NAMES = {name: m.PART_NAMES for name, m in MODULES.items()}
SUBTYPES = {name: m.SUBTYPES for name, m in MODULES.items()}
VARIETY_MODULES = {"chair": chair_variety, "table": table_variety, "airplane": airplane_variety,
                   "human": human_variety}
# the variety corpus: the original sub-types, then the new ones
VARIETY_SUBTYPES = {name: MODULES[name].SUBTYPES + m.SUBTYPES for name, m in VARIETY_MODULES.items()}
VARIETY_STREAM = 0x7A7E  # the third word of the variety corpus's seed sequence
# random part assemblies (lamps, mugs, vehicles, shelves, animals, free ones): a variety-corpus category only, so
# CATEGORIES, the bundled collections and `procedural:all` stay the four; `procedural:any` mixes all five
VARIETY_MODULES["assembly"] = assembly
VARIETY_SUBTYPES["assembly"] = assembly.SUBTYPES
CORPUS_CATEGORIES = CATEGORIES + ("assembly",)


def generate_shape(category: str, seed: int = 0, index: int = 0, subtype: str | None = None) -> LabelledMesh:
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


def generate_variety_shape(category: str, seed: int = 0, index: int = 0, subtype: str | None = None) -> LabelledMesh:
    """One shape of the variety corpus (in metres, before normalisation) with its per-face part labels.

    DECISION: the shape is checked (watertight, one component, every declared part present) and, in the
    rare case a union comes out otherwise (measured: 4 of 2400 shapes, slivers where bent tubes or drawer
    fronts nearly touch), drawn again from the next stream `[seed, index, VARIETY_STREAM, attempt]`;
    `params["attempt"]` records which. Still deterministic from (seed, index).
    """
    if category not in VARIETY_MODULES:
        raise ValueError(f"unknown category {category!r}; the generators know {list(CORPUS_CATEGORIES)}")
    names = VARIETY_SUBTYPES[category]
    if subtype is None:
        subtype = names[index % len(names)]
    elif subtype not in names:
        raise ValueError(f"{category}: unknown subtype {subtype!r}; expected one of {list(names)}")
    original = MODULES[category].SUBTYPES if category in MODULES else ()
    module = MODULES[category] if subtype in original else VARIETY_MODULES[category]
    for attempt in range(MAX_ATTEMPTS):
        words = [int(seed), int(index), VARIETY_STREAM] + ([attempt] if attempt else [])
        assembly, params = module.generate(np.random.default_rng(words), subtype)
        shape = assembly.build(category=category, subtype=subtype, seed=int(seed), index=int(index),
                               params={**params, "corpus": "variety", "attempt": attempt})
        if is_clean(shape):
            return shape
    raise RuntimeError(f"{category} {subtype} seed {seed} index {index}: no clean shape in {MAX_ATTEMPTS} attempts")


MAX_ATTEMPTS = 8


def is_clean(shape: LabelledMesh) -> bool:
    """Watertight after merging coincident vertices, one connected component, every part in
    `parts_used` owning faces: what the corpus promises of every shape."""
    import trimesh

    m = trimesh.Trimesh(shape.vertices, shape.faces, process=True)
    if not (m.is_watertight and m.is_winding_consistent and m.body_count == 1 and m.volume > 0):
        return False
    return set(np.unique(shape.face_labels).tolist()) == set(shape.parts_used)
