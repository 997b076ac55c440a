"""Assemble the real development meshes (chairs, tables, airplanes, humans; with --other ten more types) from
package sources.

Every mesh comes from a package of a public registry (Debian) or a public repository snapshot; the
table in docs/real_meshes.md lists each source, its version and licence. This script turns the
unpacked sources into one OBJ per shape in the project's canonical frame (y up, front towards +z,
airplane noses at +z) under OUT/raw/CATEGORY/, with OUT/raw/sources.csv naming where each came
from. `fine2coarse prepare OUT/raw/CATEGORY --up y --category CATEGORY` then makes the datasets.

Getting the sources (nothing here downloads; run these first)::

    cd DEBS && apt-get download gl-117-data ufoai-data minetest-mod-homedecor
    dpkg -x gl-117-data_*.deb x && dpkg -x ufoai-data_*.deb ufo && dpkg -x minetest-mod-homedecor_*.deb hd
    unzip ufo/usr/share/games/ufoai/base/0models.pk3 'models/aircraft/*' 'models/objects/*' 'models/animals/*' \
        'models/aliens/bloodspider/*' -d ufo_pk3
    # TOSCA's meshes: data/tosca-off/ of the public repository NafieAmrani/becos-code (commit 4095552)
    # Kenney's Furniture Kit and KayKit's Furniture Bits (both CC0): GLB files in the public repository
    #   matteocollina/3D-Room (commit f63b53f), static/models/kenney-furniture-kit and .../kaykit-furniture-kit
    apt-get install assimp-utils   # the `assimp` command reads the 3DS files

    python scripts/collect_real_meshes.py --debs DEBS --tosca BECOS/data/tosca-off --room ROOM \
        --out /work/realdata --sample /tmp/real_cc0
    fine2coarse prepare /work/realdata/raw/CATEGORY --out /work/realdata/prepared/CATEGORY --category CATEGORY --up y
    fine2coarse prepare /tmp/real_cc0 --out data_samples/real --up y      # the shipped CC0 sample
    # the other types (OTHER_TYPES); Kenney's Toy Car Kit (CC0): public/models/vehicles of the public repository
    #   andrewloable/MindanaoTruckSimulator (commit e03fb3b)
    python scripts/collect_real_meshes.py --other --debs DEBS --tosca BECOS/data/tosca-off --room ROOM \
        --toycar TRUCKSIM --out /work/realdata
    fine2coarse prepare /work/realdata/raw_other/TYPE --out /work/realdata/prepared_other/TYPE --category TYPE --up y

Formats: OFF/OBJ go through trimesh; 3DS through the `assimp` command (Debian `assimp-utils`), which
applies the node transforms; MD2 (UFO:AI) through the small reader below (first frame; the format:
a 68-byte header of 17 int32, frames of scale, translate, name and one byte triple per vertex,
triangles as uint16 vertex indices).

The orientation of each source was set by rendering the converted meshes from the front, side and
top (ROTATIONS below: a 3x3 matrix per source that takes its frame to the canonical one); chairs then
get a quarter turn about y that puts their back (the top quarter of their height) at -z, tables their
longer side along x (face_front).
"""

from __future__ import annotations

import argparse
import csv
import struct
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import trimesh

from fine2coarse.data.generators import PART_NAMES

# Source-frame -> canonical (y up, front +z) rotations, decided from renders of every source.
I3 = np.eye(3)
ROT_Y_PLUS_90 = np.array([[0, 0, 1.0], [0, 1.0, 0], [-1.0, 0, 0]])  # nose at -x -> nose at +z
Z_UP_TO_Y_UP = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # (x, y, z) -> (x, z, -y)


def debian_licence(copyright_file: Path, relpath: str) -> str:
    """The licence of `relpath` in a machine-readable Debian copyright file (DEP-5: the last matching
    Files stanza wins)."""
    import fnmatch

    found, files = "", []
    for block in copyright_file.read_text(errors="replace").split("\n\n"):
        lines = block.splitlines()
        if not lines or not lines[0].startswith("Files:"):
            continue
        files, lic, key = [], "", None
        for line in lines:
            if line.startswith("Files:"):
                key = "files"
                files += line[6:].split()
            elif line.startswith("License:"):
                lic, key = line[8:].strip(), None
            elif line[:1].isspace() and key == "files":
                files += line.split()
            elif not line[:1].isspace():
                key = None
        if any(fnmatch.fnmatch(relpath, pat) for pat in files):
            found = lic
    return found


def read_md2(path: Path, frame: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) of one frame and triangles (F, 3) of a Quake-II MD2 model."""
    data = path.read_bytes()
    h = struct.unpack("<17i", data[:68])
    ident, version = h[0], h[1]
    if ident != 0x32504449 or version != 8:
        raise ValueError(f"{path}: not an MD2 model (ident {ident:#x}, version {version})")
    framesize, num_xyz, num_tris, num_frames = h[4], h[6], h[8], h[10]
    ofs_tris, ofs_frames = h[13], h[14]
    if not 0 <= frame < num_frames:
        raise ValueError(f"{path}: frame {frame} not in [0, {num_frames})")
    off = ofs_frames + frame * framesize
    scale = np.array(struct.unpack("<3f", data[off:off + 12]))
    translate = np.array(struct.unpack("<3f", data[off + 12:off + 24]))
    raw = np.frombuffer(data, np.uint8, num_xyz * 4, off + 40).reshape(num_xyz, 4)[:, :3]
    V = raw.astype(np.float64) * scale + translate
    tris = np.frombuffer(data, np.uint16, num_tris * 6, ofs_tris).reshape(num_tris, 6)[:, :3]
    # MD2 is z up (Quake); faces are wound clockwise seen from outside.
    return V, tris[:, ::-1].astype(np.int64)


def read_with_assimp(path: Path) -> tuple[np.ndarray, np.ndarray]:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "mesh.obj"
        r = subprocess.run(["assimp", "export", str(path), str(out)], capture_output=True, text=True)
        if r.returncode != 0 or not out.exists():
            raise ValueError(f"{path}: assimp could not convert it ({r.stdout.strip().splitlines()[-1:]})")
        m = trimesh.load(out, force="mesh", process=False)
    return np.asarray(m.vertices, float), np.asarray(m.faces, np.int64)


def read_any(path: Path) -> tuple[np.ndarray, np.ndarray]:
    suffix = path.suffix.lower()
    if suffix == ".md2":
        return read_md2(path)
    if suffix == ".3ds":
        return read_with_assimp(path)
    m = trimesh.load(path, force="mesh", process=False)
    return np.asarray(m.vertices, float), np.asarray(m.faces, np.int64)


# (category, relative path under its source root, rotation) per source.
GL117 = "usr/share/games/gl-117/models"
GL117_PLANES = ["gl-117", "gl-14", "gl-14b", "gl-14c", "gl-14d", "gl-15", "gl-16", "gl-21", "gl-21b",
                "gl-29", "gl-50", "transp1", "transp2", "transp4"]
UFO = "models"  # inside ufoai-data's 0models.pk3 (a zip), unpacked into DEBS/ufo_pk3/
UFO_PLANES = ["aircraft/drop_firebird/firebird_flying", "aircraft/drop_herakles/herakles_1",
              "aircraft/drop_raptor/drop_raptor", "aircraft/inter_dragon/inter_dragon",
              "aircraft/inter_saracen/saracen_flying", "aircraft/inter_starchaser/starchaser",
              "aircraft/inter_stiletto/stiletto", "aircraft/inter_stingray/stingray_flying"]
UFO_CHAIRS = ["objects/furniture/chairs/" + n
              for n in ("bank1", "bench", "chair", "chair1", "chair2", "chair3", "stleer")]
UFO_TABLES = ["objects/furniture/desk/desk", "objects/furniture/comptable/comptable"]
HD = "usr/share/games/minetest/mods/homedecor"
HD_CHAIRS = ["homedecor_seating/models/" + n for n in (
    "homedecor_deckchair", "homedecor_bench_large_1", "homedecor_bench_large_2", "homedecor_office_chair_upscale",
    "homedecor_office_chair_basic", "lrfurn_sofa_long", "lrfurn_sofa_short", "lrfurn_armchair",
    "homedecor_kitchen_chair", "forniture_armchair")]
HD_TABLES = ["homedecor_tables/models/" + n for n in (
    "homedecor_table_small_square", "homedecor_table_large_square", "homedecor_table_small_round")] + [
    "homedecor_office/models/homedecor_desk", "homedecor_misc/models/homedecor_pool_table"]
KENNEY = "static/models/kenney-furniture-kit"  # in the repository matteocollina/3D-Room (f63b53f)
KENNEY_CHAIRS = ["bench", "benchCushion", "benchCushionLow", "chair", "chairCushion", "chairDesk",
                 "chairModernCushion", "chairModernFrameCushion", "chairRounded", "loungeChair",
                 "loungeChairRelax", "loungeDesignChair", "loungeDesignSofa", "loungeSofa", "loungeSofaLong",
                 "stoolBar", "stoolBarSquare"]
KENNEY_TABLES = ["table", "tableCloth", "tableCoffee", "tableCoffeeGlass", "tableCoffeeGlassSquare",
                 "tableCoffeeSquare", "tableCross", "tableCrossCloth", "tableGlass", "tableRound", "sideTable",
                 "sideTableDrawers", "desk", "deskCorner"]
KAYKIT = "static/models/kaykit-furniture-kit"
# the *_wood variants are the same geometry as their plain twins (another material): left out
KAYKIT_CHAIRS = ["armchair", "armchair_pillows", "chair_a", "chair_b", "chair_c", "chair_desk_a", "chair_desk_b",
                 "chair_stool", "couch", "couch_pillows"]
KAYKIT_TABLES = ["desk", "desk_large", "table_low", "table_medium", "table_medium_long", "table_small"]
TOSCA_HUMANS = [f"david{i}" for i in (0, 1, 6, 10, 11, 12, 13)] + [f"michael{i}" for i in range(20)] + [
    f"victoria{i}" for i in (0, 1, 2, 4, 7, 10, 12, 17, 21, 23, 24, 25)]


def plan(debs: Path, tosca: Path, room: Path, rotations: dict) -> list[dict]:
    items = []

    def add(cat, src, path, name, licence, redistribute):
        items.append(dict(category=cat, source=src, path=path, name=name, licence=licence,
                          redistribute=redistribute, rotation=rotations.get(src, I3)))

    for n in GL117_PLANES:
        add("airplane", "gl-117-data 1.3.2-3.1", debs / "x" / GL117 / f"{n}.3ds", f"gl117_{n}", "GPL-2", "yes")
    for cat, names in (("airplane", UFO_PLANES), ("chair", UFO_CHAIRS), ("table", UFO_TABLES)):
        for n in names:
            add(cat, "ufoai-data 2.5-2", debs / "ufo_pk3" / UFO / f"{n}.md2", "ufo_" + n.split("/")[-1],
                "GPL-2+", "yes")
    for cat, names in (("chair", HD_CHAIRS), ("table", HD_TABLES)):
        for n in names:
            add(cat, "minetest-mod-homedecor", debs / "hd" / HD / f"{n}.obj", "hd_" + n.split("/")[-1],
                "CC-BY-SA-4.0 (Vanessa Ezekowitz)", "yes (attribution, share-alike)")
    for cat, names in (("chair", KENNEY_CHAIRS), ("table", KENNEY_TABLES)):
        for n in names:
            add(cat, "Kenney Furniture Kit 1.0 (matteocollina/3D-Room f63b53f)", room / KENNEY / f"{n}.glb",
                f"kenney_{n}", "CC0-1.0 (Kenney)", "yes")
    for cat, names in (("chair", KAYKIT_CHAIRS), ("table", KAYKIT_TABLES)):
        for n in names:
            add(cat, "KayKit Furniture Bits (matteocollina/3D-Room f63b53f)", room / KAYKIT / f"{n}.glb",
                f"kaykit_{n}", "CC0-1.0 (Kay Lousberg)", "yes")
    for n in TOSCA_HUMANS:
        add("human", "TOSCA (NafieAmrani/becos-code 4095552)", tosca / f"{n}.off", f"tosca_{n}",
            "TOSCA: free for research use", "no")
    return items


# ---- development meshes of other types (not the four categories): raw_other/TYPE/ -----------------------------
# Per source: (label, licence, redistribution, root under the command-line folders). The licence of a Debian
# file is read again from its package's copyright file.
OTHER_SOURCES = {
    "kenney": ("Kenney Furniture Kit 1.0 (matteocollina/3D-Room f63b53f)", "CC0-1.0 (Kenney)", "yes"),
    "kaykit": ("KayKit Furniture Bits (matteocollina/3D-Room f63b53f)", "CC0-1.0 (Kay Lousberg)", "yes"),
    "tinytreats": ("KayKit Tiny Treats Bubbly Bathroom (matteocollina/3D-Room f63b53f)", "CC0-1.0 (Kay Lousberg)",
                   "yes"),
    "toycar": ("Kenney Toy Car Kit (andrewloable/MindanaoTruckSimulator e03fb3b)", "CC0-1.0 (Kenney)", "yes"),
    "hd": ("minetest-mod-homedecor", "CC-BY-SA-4.0 (Vanessa Ezekowitz)", "yes (attribution, share-alike)"),
    "ufo": ("ufoai-data 2.5-2", "GPL-2+", "yes"),
    "tosca": ("TOSCA (NafieAmrani/becos-code 4095552)", "TOSCA: free for research use", "no"),
}
# type -> [(source, path under the source's root without the suffix)]; names are kept as published.
OTHER_TYPES = {
    "animal": [("tosca", n) for n in ("cat0", "cat2", "cat5", "dog0", "dog3", "dog6", "horse0", "horse5",
                                      "horse7", "wolf0", "wolf2", "centaur0")]
    + [("ufo", "animals/crocodile/croc"), ("ufo", "aliens/bloodspider/bloodspider")],
    "appliance": [("kenney", n) for n in ("dryer", "washer", "washerDryerStacked", "kitchenFridge",
                                          "kitchenFridgeLarge", "kitchenFridgeSmall", "kitchenStove",
                                          "kitchenStoveElectric")]
    + [("hd", "homedecor_kitchen/models/homedecor_refrigerator"),
       ("hd", "homedecor_gastronomy/models/homedecor_coffeemaker"),
       ("ufo", "objects/furniture/automat/automat"), ("ufo", "objects/furniture/automat/sodamachine"),
       ("ufo", "objects/furniture/automat/waterdisp"), ("ufo", "objects/furniture/coffeemaker/coffeemaker")],
    "bathroom": [("kenney", n) for n in ("shower", "showerRound", "toilet", "toiletSquare")]
    + [("hd", "homedecor_bathroom/models/" + n) for n in (
        "homedecor_bathroom_sink", "homedecor_bathtub_clawfoot", "homedecor_toilet_closed",
        "homedecor_toilet_open", "homedecor_medicine_cabinet")]
    + [("ufo", "objects/bathroom/" + n) for n in ("sink", "toilet", "urinal", "wc")],
    "bed": [("kenney", n) for n in ("bedBunk", "bedDouble", "bedSingle")]
    + [("kaykit", n) for n in ("bed_double_a", "bed_double_b", "bed_single_a", "bed_single_b")]
    + [("hd", "homedecor_bedroom/models/" + n) for n in (
        "homedecor_bed_extended", "homedecor_bed_kingsize", "homedecor_bed_regular")]
    + [("ufo", "objects/furniture/bed/bed"), ("ufo", "objects/furniture/bed/bed1"),
       ("ufo", "objects/furniture/campbed/campbed")],
    "cabinet": [("kenney", n) for n in ("cabinetBed", "cabinetBedDrawer", "cabinetBedDrawerTable", "kitchenCabinet",
                                        "kitchenCabinetDrawer", "kitchenBar")]
    + [("kaykit", n) for n in ("cabinet_medium", "cabinet_small")]
    + [("hd", "homedecor_kitchen/models/homedecor_kitchen_cabinet"),
       ("hd", "homedecor_office/models/homedecor_filing_cabinet"),
       ("hd", "homedecor_wardrobe/models/homedecor_bedroom_wardrobe"),
       ("hd", "homedecor_misc/models/homedecor_dvd_cabinet"), ("ufo", "objects/furniture/locker/locker2")],
    "electronics": [("kenney", n) for n in ("radio", "speaker", "speakerSmall", "televisionModern",
                                            "televisionVintage")]
    + [("kaykit", n) for n in ("monitor", "keyboard", "gameconsole_handheld")]
    + [("hd", "homedecor_electronics/models/" + n) for n in (
        "homedecor_speaker_large", "homedecor_speaker_small", "homedecor_telephone")]
    + [("hd", "plasmascreen/models/plasmascreen_tv"), ("ufo", "objects/switchboard/switchboard")],
    "lamp": [("kenney", n) for n in ("lampRoundFloor", "lampSquareFloor")]
    + [("kaykit", n) for n in ("lamp_desk", "lamp_standing", "lamp_table")]
    + [("hd", "homedecor_lighting/models/" + n) for n in (
        "homedecor_desk_lamp", "homedecor_standing_lamp", "homedecor_table_lamp", "homedecor_oil_lamp",
        "homedecor_ground_lantern", "homedecor_chandelier")]
    + [("hd", "lavalamp/models/lavalamp"), ("ufo", "objects/furniture/desklamp/desklamp"),
       ("ufo", "objects/city/light/light")],
    "plant": [("kenney", "pottedPlant"), ("kaykit", "cactus_large"), ("kaykit", "cactus_small"),
              ("tinytreats", "plant")]
    + [("hd", "homedecor_misc/models/homedecor_potted_plant"), ("hd", "homedecor_misc/models/homedecor_flowerpot"),
       ("hd", "homedecor_exterior/models/homedecor_shrubbery")]
    + [("ufo", "objects/vegi/" + n) for n in ("ficus/ficus", "fern/fern", "palm_plant/palm_plant",
                                               "plant_v1/plant_v1", "banana/banana")]
    + [("ufo", "objects/furniture/flowerpot2/flowerpot2")],
    "shelf": [("kenney", "bookcaseClosed")]
    + [("kaykit", n) for n in ("shelf_a_big", "shelf_a_small", "shelf_b_big", "shelf_b_small")]
    + [("hd", "homedecor_3d_extras/models/homedecor_3d_bookshelf"),
       ("hd", "homedecor_furniture/models/homedecor_openframe_bookshelf"),
       ("hd", "homedecor_3d_extras/models/homedecor_3d_vessels_shelf"),
       ("hd", "homedecor_gastronomy/models/homedecor_wine_rack")],
    "vehicle": [("toycar", n) for n in ("vehicle-monster-truck", "vehicle-racer", "vehicle-suv", "vehicle-truck")]
    + [("ufo", "objects/cars/" + n) for n in ("4x4/4x4", "buggy/buggy", "car2/car2a", "car3/car3", "car4/car",
                                               "golf/car1", "hummer/hummer", "jeep/jeep", "policecar/policecar",
                                               "van3/van")]
    + [("ufo", "objects/vehicles/motorbike/motorbike"), ("ufo", "objects/vehicles/tractor/tractor")],
}
OTHER_SUFFIX = {"kenney": ".glb", "kaykit": ".glb", "tinytreats": ".glb", "toycar": ".glb", "hd": ".obj",
                "ufo": ".md2", "tosca": ".off"}


def other_name(source: str, rel: str) -> str:
    """The file name (no suffix) of a development mesh of another type: source prefix and the model's name,
    with the folder when the name alone is ambiguous (UFO:AI's `car1`, `car`, `van`)."""
    parts = rel.split("/")
    stem = parts[-1]
    if source == "ufo" and len(parts) > 1 and parts[-2] != stem:
        stem = f"{parts[-2]}_{stem}"
    return f"{source}_{stem}".replace("-", "_")


# Front (+z) of the other types, decided from front / side / top projections: Kenney's and KayKit's kits, the
# Toy Car Kit and TOSCA's animals (after Z_UP_TO_Y_UP) face +z; homedecor models face -z (a half turn); UFO:AI's
# map objects face +x or vary per model (OTHER_QUARTERS).
OTHER_SOURCE_QUARTERS = {"hd": 2}
OTHER_QUARTERS = {"ufo_4x4": 1, "ufo_buggy": 1, "ufo_golf_car1": 1, "ufo_jeep": 1,  # modelled nose at -x
                  "ufo_hummer": 3, "ufo_policecar": 3, "ufo_van3_van": 3, "ufo_tractor": 3,  # nose at +x
                  # homedecor beds (upright by ROTATION_OVERRIDES) lie along x, pillow at -x: head to -z as the kits'
                  "hd_homedecor_bed_extended": 3, "hd_homedecor_bed_kingsize": 3, "hd_homedecor_bed_regular": 3,
                  # UFO:AI's toilet and sink have their tank and tap at +z; its urinal opens towards +x
                  "ufo_bathroom_toilet": 2, "ufo_bathroom_sink": 2, "ufo_bathroom_urinal": 3}


def other_quarter(name: str) -> int:
    """Quarter turns about +y that put the front of the other-type mesh `name` at +z."""
    return OTHER_QUARTERS.get(name, OTHER_SOURCE_QUARTERS.get(name.split("_")[0], 0))


def plan_other(roots: dict, rotations: dict, types: dict | None = None) -> list[dict]:
    """Items (as plan's) of the development meshes of other types (default OTHER_TYPES). roots: source key ->
    folder the paths in `types` are relative to; rotations: source label -> 3x3 (identity when absent)."""
    items = []
    for cat, entries in (OTHER_TYPES if types is None else types).items():
        for source, rel in entries:
            label, licence, redistribute = OTHER_SOURCES[source]
            items.append(dict(category=cat, source=label, path=roots[source] / (rel + OTHER_SUFFIX[source]),
                              name=other_name(source, rel), licence=licence, redistribute=redistribute,
                              rotation=rotations.get(label, I3)))
    return items


# ---- part labels of the TOSCA bodies (a labelled real collection for co-segmentation) -----------------------
HUMAN_PARTS = PART_NAMES["human"]  # the procedural humans' label ids: 0 head, 1 torso, 2 arm, 3 leg
CROTCH, NECK = 0.47, 0.86  # fractions of the height: legs below, head and neck above
SHOULDER = 1.3  # the shoulder joint: this many times the waist half-width from the body's axis


def t_pose_labels(V: np.ndarray) -> np.ndarray:
    """Per-vertex part labels (HUMAN_PARTS ids) of a body standing in a T pose, y up, arms along x.

    Rules on the height fraction h and the distance from the body's axis, decided from renders of the three
    TOSCA subjects' pose 0: leg below h = CROTCH, head (with the neck) above NECK, arm where the vertex is
    further from the axis than SHOULDER x the waist's half-width (h 0.55-0.65, below the arms), torso the
    rest. V: (V, 3) -> (V,) int64"""
    y = V[:, 1]
    h = (y - y.min()) / (y.max() - y.min())
    waist = (h > 0.55) & (h < 0.65)
    if not waist.any():
        raise ValueError("no vertex at the waist (0.55-0.65 of the height): expected a densely meshed body")
    off = np.abs(V[:, 0] - np.median(V[waist, 0]))
    lab = np.full(len(V), 1)
    lab[h < CROTCH] = 3
    lab[(h >= CROTCH) & (off > SHOULDER * off[waist].max())] = 2
    lab[h > NECK] = 0
    return lab


def face_labels(vertex_labels: np.ndarray, F: np.ndarray) -> np.ndarray:
    """The label most of a face's three vertices have (ties: the lowest id). (F, 3) -> (F,) int16"""
    votes = np.stack([(vertex_labels[F] == k).sum(1) for k in range(len(HUMAN_PARTS))], axis=1)
    return votes.argmax(1).astype(np.int16)


def _triangle_set(F: np.ndarray) -> np.ndarray:
    """The triangles as sorted vertex-index triples in sorted order: equal for two meshes exactly when they
    have the same triangles, whatever the face order and winding."""
    return np.unique(np.sort(F, axis=1), axis=0)


def write_tosca_labels(raw_human: Path) -> int:
    """Part-label sidecars (fine2coarse.data.labels) for the TOSCA bodies in raw_human: every pose of a subject
    shares the subject's vertex numbering and triangles, so pose 0 (a T pose) is labelled by t_pose_labels and
    its vertex labels carry over to the other poses by index (checked: the same triangles as vertex-index sets,
    in any face order and winding). A pose whose triangles differ from pose 0's is skipped with a one-line
    reason. -> the number of sidecars written."""
    from fine2coarse.data.labels import sidecar_path, write_sidecar

    written = 0
    subjects = sorted({n.removeprefix("tosca_").rstrip("0123456789") for n in (p.stem for p in
                       raw_human.glob("tosca_*.obj"))})
    for subject in subjects:
        template = raw_human / f"tosca_{subject}0.obj"
        if not template.is_file():
            print(f"labels: no {template.name} (the T pose of {subject}); its poses stay unlabelled")
            continue
        t = trimesh.load(template, process=False, force="mesh")
        try:
            vertex = t_pose_labels(np.asarray(t.vertices))
        except ValueError as e:
            print(f"labels: skip {subject}: {template.name}: {e}")
            continue
        key = _triangle_set(np.asarray(t.faces))
        for path in sorted(raw_human.glob(f"tosca_{subject}[0-9]*.obj")):
            m = t if path == template else trimesh.load(path, process=False, force="mesh")
            F = np.asarray(m.faces)
            if len(m.vertices) != len(t.vertices) or F.shape != key.shape or not (_triangle_set(F) == key).all():
                print(f"labels: skip {path.name}: its triangles are not those of {template.name}")
                continue
            write_sidecar(sidecar_path(path), face_labels(vertex, F), HUMAN_PARTS, category="human",
                          labelled_from=template.name)
            written += 1
    return written


def _turn(quarter: int) -> np.ndarray:
    """Rotation about +y by quarter * 90 degrees."""
    c, s = [(1, 0), (0, 1), (-1, 0), (0, -1)][quarter % 4]
    return np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]], float)


def _quarter_towards(d: np.ndarray, target: np.ndarray) -> int:
    """The quarter turn about y that takes the horizontal direction d = (dx, dz) closest to target."""
    best = max(range(4), key=lambda q: float((_turn(q) @ np.array([d[0], 0, d[1]]))[[0, 2]] @ target))
    return best


def face_front(V: np.ndarray, category: str) -> np.ndarray:
    """A quarter turn about y that puts the front at +z, from the shape itself:

    - chair: the top quarter (by height) is the back, so its centroid goes to -z; a seat without a back
      (that centroid within 1.5 % of the diagonal from the centre; stools: 0.5 %, chairs 2.4-15 %) is
      turned like a table;
    - table: the longer horizontal side along x (tables have no front);
    - airplane, human: unchanged (set per source: noses at +z; TOSCA's bodies all face -y in their
      z-up frame: on the standing poses the feet (lowest 4 %) reach 13 units towards -y past the ankles).
    """
    lo, hi = V.min(0), V.max(0)
    h = hi[1] - lo[1]
    centre = (lo + hi) / 2
    if category == "chair":
        top = V[V[:, 1] > hi[1] - 0.25 * h]
        d = (top.mean(0) - centre)[[0, 2]]
        if np.linalg.norm(d) > 0.015 * np.linalg.norm(hi - lo):
            return _turn(_quarter_towards(d, np.array([0.0, -1.0])))
        category = "table"  # no back (a stool, a bench): like a table, the longer side along x
    if category == "table":
        ext = hi - lo
        return np.eye(3) if ext[0] >= ext[2] else _turn(1)
    return np.eye(3)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--debs", type=Path, required=True, help="folder with the unpacked Debian packages")
    ap.add_argument("--tosca", type=Path, required=True, help="folder with TOSCA's .off files")
    ap.add_argument("--room", type=Path, required=True, help="checkout of matteocollina/3D-Room (the two kits)")
    ap.add_argument("--toycar", type=Path, default=None,
                    help="checkout of andrewloable/MindanaoTruckSimulator (Kenney's Toy Car Kit; with --other)")
    ap.add_argument("--other", action="store_true",
                    help="write the development meshes of other types (OTHER_TYPES) under OUT/raw_other/TYPE/ "
                         "instead of the four categories")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--identity", action="store_true", help="write the source frames (to decide rotations)")
    ap.add_argument("--sample", type=Path, default=None,
                    help="also copy the CC0 meshes (free to redistribute) into SAMPLE/CATEGORY/ for data_samples/real")
    a = ap.parse_args(argv)
    rotations = {} if a.identity else ROTATIONS
    rows = []
    raw = "raw_other" if a.other else "raw"
    if a.other:
        if a.toycar is None:
            ap.error("--other needs --toycar (the checkout holding Kenney's Toy Car Kit)")
        hd_root = a.debs / "hd/usr/share/games/minetest/mods/homedecor"
        kits = a.room / "static/models"
        roots = dict(kenney=kits / "kenney-furniture-kit", kaykit=kits / "kaykit-furniture-kit",
                     tinytreats=kits / "tiny-treats-bubbly-bathroom", toycar=a.toycar / "public/models/vehicles",
                     hd=hd_root, ufo=a.debs / "ufo_pk3" / UFO, tosca=a.tosca)
        items = plan_other(roots, rotations)
    else:
        items = plan(a.debs, a.tosca, a.room, rotations)
    copyrights = {"ufoai-data 2.5-2": (a.debs / "ufo/usr/share/doc/ufoai-data/copyright", "base/"),
                  "minetest-mod-homedecor": (a.debs / "hd/usr/share/doc/minetest-mod-homedecor/copyright", "")}
    for it in items:
        if it["source"] in copyrights:  # the per-file licence from the package's copyright file
            cfile, prefix = copyrights[it["source"]]
            root = a.debs / ("ufo_pk3" if prefix else "hd/usr/share/games/minetest/mods/homedecor")
            lic = debian_licence(cfile, prefix + str(it["path"].relative_to(root)))
            if lic:
                it["licence"] = lic
        dst = a.out / raw / it["category"] / f"{it['name']}.obj"
        try:
            V, F = read_any(it["path"])
        except (OSError, ValueError) as e:
            print(f"skip {it['path']}: {e}")
            continue
        R = ROTATION_OVERRIDES.get(it["name"], it["rotation"]) if not a.identity else I3
        V = V @ np.asarray(R).T
        if np.linalg.det(R) < 0:
            F = F[:, ::-1]
        if not a.identity:
            V = V @ (_turn(other_quarter(it["name"])) if a.other else face_front(V, it["category"])).T
        dst.parent.mkdir(parents=True, exist_ok=True)
        trimesh.Trimesh(V, F, process=False).export(dst)
        rows.append({k: it[k] for k in ("category", "name", "source", "licence", "redistribute")} |
                    {"file": str(dst.relative_to(a.out)), "origin": str(it["path"])})
    with open(a.out / raw / "sources.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    if a.sample is not None:
        import shutil

        for r in rows:
            if r["licence"].startswith("CC0"):
                dst = a.sample / r["category"] / Path(r["file"]).name
                dst.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(a.out / r["file"], dst)
        with open(a.sample / "sources.csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=["category", "name", "source", "licence"], extrasaction="ignore")
            w.writeheader()
            w.writerows(r for r in rows if r["licence"].startswith("CC0"))
    if not a.other and (a.out / "raw" / "human").is_dir():
        print("labels: wrote", write_tosca_labels(a.out / "raw" / "human"), "TOSCA part-label sidecars")
    counts = {}
    for r in rows:
        counts[r["category"]] = counts.get(r["category"], 0) + 1
    print("wrote", counts)
    return 0


QUAKE_TO_CANONICAL = np.array([[0, 1.0, 0], [0, 0, 1.0], [1.0, 0, 0]])  # z up, facing +x -> y up, +z
ROTATIONS = {
    "TOSCA (NafieAmrani/becos-code 4095552)": Z_UP_TO_Y_UP,  # z up, facing -y -> y up, facing +z
    "gl-117-data 1.3.2-3.1": ROT_Y_PLUS_90,  # y up, nose at -x
    "ufoai-data 2.5-2": QUAKE_TO_CANONICAL,
    "minetest-mod-homedecor": I3,
    "Kenney Furniture Kit 1.0 (matteocollina/3D-Room f63b53f)": I3,
    "KayKit Furniture Bits (matteocollina/3D-Room f63b53f)": I3,
}
# Models of a source whose frame differs from the rest of it. Three homedecor seats are modelled z up (the rest of
# the mod is y up): with the source's identity they lay on their sides, an armchair's side profile seen from above
# (found on front / side / top projections of every prepared shape; the shipped chair network then scored 10-21 %
# IoU on them against 37-68 % for k-means boxes).
# Three homedecor beds likewise (their mattress faced the side: 41-49 % of the area had a horizontal normal).
ROTATION_OVERRIDES: dict = {name: Z_UP_TO_Y_UP for name in (
    "hd_forniture_armchair", "hd_homedecor_kitchen_chair", "hd_lrfurn_armchair",
    "hd_homedecor_bed_extended", "hd_homedecor_bed_kingsize", "hd_homedecor_bed_regular")}

if __name__ == "__main__":
    raise SystemExit(main())
