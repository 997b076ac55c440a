"""Gallery pictures of the variety corpus: docs/corpus_<category>.png, shapes coloured by part.

    python scripts/make_corpus_gallery.py [--category chair ...] [--seed 0] [--start 0] [--count 16] [--out docs]

Shape i of the picture is `generate_variety_shape(category, seed, start + i)`, so the first pictures show
every sub-type in turn (the sub-type is the index modulo the number of sub-types). Off-screen PyVista.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
os.environ.setdefault("PYVISTA_OFF_SCREEN", "true")

from fine2coarse.data.generators import CATEGORIES, CORPUS_CATEGORIES, generate_variety_shape  # noqa: E402
from fine2coarse.data.views import collection_plotter  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--category", nargs="*", default=list(CATEGORIES), choices=CORPUS_CATEGORIES)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--start", type=int, default=0)
    p.add_argument("--count", type=int, default=16)
    p.add_argument("--columns", type=int, default=4)
    p.add_argument("--out", default=str(ROOT / "docs"))
    args = p.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for cat in args.category:
        shapes = [generate_variety_shape(cat, args.seed, args.start + i) for i in range(args.count)]
        titles = [f"{s.index}: {s.subtype}" for s in shapes]
        pl = collection_plotter(shapes, columns=args.columns, titles=titles, off_screen=True,
                                window_size=(300 * args.columns,
                                             270 * ((args.count + args.columns - 1) // args.columns)))
        target = out / f"corpus_{cat}.png"
        pl.screenshot(str(target))
        pl.close()
        print(f"{cat}: {args.count} shapes -> {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
