"""One configuration for everything the paper names, with named presets.

    >>> from fine2coarse.config import Config, preset
    >>> cfg = preset("paper")                      # exactly the paper's hyper-parameters
    >>> cfg = preset("cpu").override(["epochs=50", "kappa_max=32"])
    >>> cfg.save("run/config.yaml"); Config.load("run/config.yaml") == cfg
    True

Every field carries its allowed range (or choices) in its metadata; `Config.validate` checks them and
names the key and the range in its error. The paper's values (section "Hyper-Parameters",
"Architecture Design", "Merging primitives", "Partial Symmetry Detection") are the defaults.

Decisions where the paper is silent are marked DECISION beside the field.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fine2coarse.schedules import KINDS as SCHEDULE_KINDS

CATEGORIES = ("airplane", "chair", "table", "human")


def _range(lo: float | None, hi: float | None, help: str) -> dict:
    return {"range": (lo, hi), "help": help}


def _choices(choices: tuple, help: str) -> dict:
    return {"choices": choices, "help": help}


@dataclass
class Config:
    # --- data -------------------------------------------------------------------------------------
    num_points: int = field(default=2048, metadata=_range(16, 65536, "|X_S| surface points fed to the encoder"))
    num_volume_points: int = field(default=2048, metadata=_range(16, 65536, "|X_V| volume points for L_vol"))
    # --- encoder (section "Local shape features", after 3DILG) ------------------------------------
    num_centres: int = field(default=128, metadata=_range(1, 4096, "N furthest-point-sampled patch centres"))
    num_neighbours: int = field(default=32, metadata=_range(1, 512, "K nearest neighbours per patch"))
    width: int = field(default=128, metadata=_range(8, 1024, "token width of f_l, f_g, l_c and f_c"))
    # DECISION: the paper only says "a small PointNet"; 3DILG uses 256 hidden channels.
    patch_hidden: int = field(default=256, metadata=_range(8, 2048, "hidden width of the patch PointNet"))
    # --- transformers ("Global shape features", "Abstract cuboid features") -----------------------
    encoder_layers: int = field(default=6, metadata=_range(0, 64, "layers of ViT 1 (f_l -> f_g)"))
    decoder_layers: int = field(default=6, metadata=_range(1, 64, "layers of ViT 2 ([f_g, l_c] -> f_c)"))
    # DECISION: the paper gives no head count; 4 heads of width 32 divide the width 128 exactly.
    # DECISION: the paper's latents are "random vectors"; their scale is not given.
    latent_init_std: float = field(default=0.02, metadata=_range(0.0, None, "std of the initial cuboid latents l_c"))
    heads: int = field(default=4, metadata=_range(1, 64, "attention heads per layer"))
    mlp_ratio: float = field(default=4.0, metadata=_range(1.0, 16.0, "MLP width / token width in a layer"))
    architecture: str = field(
        default="two_vits",
        metadata=_choices(
            ("two_vits", "single_vit", "no_latents"),
            "two_vits: the paper's [f_g, l_c]; single_vit: one ViT on [l_c, f_l] (ablation); "
            "no_latents: f_c = all output tokens of one ViT (ablation)",
        ),
    )
    # DECISION: the paper's head (from CAS) uses a bare sigmoid; we add this floor to every half-size so that
    # no cuboid degenerates to zero area or volume (superquadric_parsing adds 0.03 for the same reason).
    min_half_size: float = field(
        default=0.005, metadata=_range(1e-6, 0.5, "floor of every predicted half-size (unit-diagonal shapes)")
    )
    # --- cuboid budget and the target function Gamma(phi) ------------------------------------------
    kappa_max: int = field(default=128, metadata=_range(1, 256, "kappa_max: cuboid latents M at the start"))
    kappa_min: int = field(default=7, metadata=_range(1, 256, "kappa_min: cuboids at the end (chairs: 10)"))
    kappa_min_by_category: dict = field(
        default_factory=lambda: {"chair": 10},
        metadata={"help": "per-category kappa_min that replaces kappa_min (the paper: 10 for chairs)"},
    )
    schedule: str = field(default="half-cos", metadata=_choices(SCHEDULE_KINDS, "target function Gamma(phi)"))
    # DECISION: 1.0 is the paper (Gamma reaches kappa_min at the last epoch). A smaller span lets Gamma fall over
    # that fraction of training and then holds kappa_min, leaving the final cuboids epochs to settle; short CPU
    # runs need this (see the cpu preset).
    schedule_span: float = field(
        default=1.0, metadata=_range(0.01, 1.0, "fraction of training over which Gamma falls to kappa_min")
    )
    # --- loss ("Loss Formulation") -----------------------------------------------------------------
    lambda_vol: float = field(default=10.0, metadata=_range(0.0, None, "lambda_vol, weight of L_vol"))
    lambda_surf: float = field(default=1.0, metadata=_range(0.0, None, "lambda_surf, weight of L_surf"))
    lambda_abs: float = field(default=1e-3, metadata=_range(0.0, None, "lambda_abs, weight of L_abs"))
    alpha: float = field(default=1.2, metadata=_range(0.0, None, "alpha, weight of L_{P->X}"))
    beta: float = field(default=0.8, metadata=_range(0.0, None, "beta, weight of L_{X->P}"))
    # DECISION: the paper keeps the sample density constant; we keep M_active * J = this total.
    primitive_samples: int = field(
        default=4096, metadata=_range(6, 1 << 20, "total samples over active cuboids: J = ceil(total / active)")
    )
    min_samples_per_cuboid: int = field(default=6, metadata=_range(1, 65536, "lower bound on J"))
    # DECISION: the paper weights by "its size S_m" (area or volume) without a normalisation; we take it
    # literally ("raw"). "normalized" (S_m / sum S_m, as superquadric_parsing) left thin plate-like cuboids in
    # cpu-preset chairs; raw did not (data_samples, 150 epochs). See losses.size_weights.
    primitive_size_weight: str = field(
        default="raw",
        metadata=_choices(("normalized", "raw"), "S_m in Eq. 1: area/volume divided by its sum over the shape, or raw"),
    )
    x_to_p_distance: str = field(
        default="sampled",
        metadata=_choices(
            ("sampled", "analytic"),
            "Delta_i^m of Eq. 4: min over the cuboid's samples (paper) or the exact point-cuboid distance",
        ),
    )
    # --- optimisation ("Hyper-Parameters") ---------------------------------------------------------
    epochs: int = field(default=1000, metadata=_range(1, 1_000_000, "training epochs (phi = epoch / epochs)"))
    # DECISION (beyond the paper): a budget of optimisation steps instead of epochs, so that a collection of
    # 50 or 500 shapes trains in the same time. With steps > 0 the run has round(steps / steps_per_epoch)
    # epochs (at least 1) and phi, Gamma(phi), pruning and the learning-rate schedule follow those epochs;
    # `epochs` and `warmup_epochs` are then unused. Setting `epochs` by an override (and not `steps`) switches
    # back to the epoch budget. See fine2coarse.train.plan_budget.
    steps: int = field(default=0, metadata=_range(0, 100_000_000,
                                                  "optimisation steps of the run (0: the budget is epochs)"))
    warmup_steps: int = field(default=0, metadata=_range(0, 100_000_000, "linear warm-up steps when steps > 0"))
    batch_size: int = field(default=16, metadata=_range(1, 4096, "shapes per batch"))
    lr: float = field(default=1e-3, metadata=_range(0.0, 1.0, "AdamW learning rate"))
    # DECISION: the paper does not give AdamW's weight decay; PyTorch's default 0.01.
    weight_decay: float = field(default=0.01, metadata=_range(0.0, 1.0, "AdamW weight decay"))
    warmup_epochs: int = field(default=5,
                               metadata=_range(0, 1_000_000, "linear warm-up epochs before cosine annealing"))
    prune_threshold: float = field(
        default=0.01, metadata=_range(0.0, 1.0, "mask latents with gamma below this on every training shape")
    )
    # --- augmentation (beyond the paper; fine2coarse.data.augment): keeps y up and the front at +z ---------
    augment_scale: float = field(default=0.0, metadata=_range(0.0, 10.0, "anisotropic scale: s_i in [1/(1+a), 1+a]"))
    augment_mirror: float = field(default=0.0, metadata=_range(0.0, 1.0, "probability of the mirror x -> -x"))
    augment_rotate: float = field(default=0.0, metadata=_range(0.0, 180.0, "max rotation about y, degrees"))
    # --- merging and downstream tasks --------------------------------------------------------------
    merge_threshold: dict = field(
        default_factory=lambda: {"airplane": 1.2, "chair": 1.4, "table": 1.0, "human": 1.0},
        metadata={"help": "theta_merge per category (paper: plane 1.2, chair 1.4, table 1.0, human 1.0)"},
    )
    default_merge_threshold: float = field(
        default=1.2, metadata=_range(0.0, None, "theta_merge for a category the table above does not name")
    )
    # DECISION: the paper calls eps_size "a small fraction" without a value. We enlarge every half-size by
    # this absolute amount, on shapes normalised to unit bounding-box diagonal (about 1% of the diagonal).
    eps_size: float = field(default=0.01, metadata=_range(0.0, 1.0, "eps_size: enlargement of half-sizes"))
    symmetry_threshold: dict = field(
        default_factory=lambda: {"table": 1e-3},
        metadata={"help": "theta_sym per category where it differs from default_symmetry_threshold"},
    )
    default_symmetry_threshold: float = field(default=5e-4, metadata=_range(0.0, None, "theta_sym"))
    # DECISION: the paper does not say on which scale theta_sym is read. We read it on the squared Chamfer
    # distance (summed over both directions) of shapes scaled to bounding-box diagonal 2 (our unit-diagonal
    # frame times this factor, about the [-1, 1] frame of 3DILG), where it separates congruent parts from
    # distinct ones on the procedural collections; see fine2coarse/downstream/symmetry.py.
    symmetry_frame_scale: float = field(
        default=2.0, metadata=_range(0.0, None, "length unit of theta_sym: the shape diagonal it is read on")
    )
    # --- run ---------------------------------------------------------------------------------------
    seed: int = field(default=0, metadata=_range(0, 2**32 - 1, "seed of every random generator"))
    device: str = field(default="auto", metadata=_choices(("auto", "cpu", "cuda"), "where to train"))
    num_workers: int = field(default=0, metadata=_range(0, 256, "DataLoader worker processes"))
    threads: int = field(default=0, metadata=_range(0, 1024, "torch CPU threads (0: decided by fine2coarse.threads)"))

    # ------------------------------------------------------------------------------------------------
    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> "Config":
        """Raise ValueError naming the key and its allowed range for any bad value."""
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            expected = f.type if isinstance(f.type, type) else _TYPES.get(f.name)
            meta = f.metadata
            if "range" in meta:
                lo, hi = meta["range"]
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise ValueError(f"config key '{f.name}': expected a number, got {_short(value)}")
                if expected is int and not isinstance(value, int):
                    raise ValueError(f"config key '{f.name}': expected an integer, got {_short(value)}")
                if not math.isfinite(value):
                    raise ValueError(f"config key '{f.name}' = {_short(value)}: expected a finite number in "
                                     f"{_fmt_range(lo, hi)}")
                if (lo is not None and value < lo) or (hi is not None and value > hi):
                    raise ValueError(f"config key '{f.name}' = {_short(value)} is out of range {_fmt_range(lo, hi)}")
            if "choices" in meta and (not isinstance(value, str) or value not in meta["choices"]):
                raise ValueError(f"config key '{f.name}' = {_short(value)}: allowed values are "
                                 f"{list(meta['choices'])}")
        if self.kappa_min > self.kappa_max:
            raise ValueError(f"config: kappa_min ({self.kappa_min}) must not exceed kappa_max ({self.kappa_max})")
        for key in ("kappa_min_by_category", "merge_threshold", "symmetry_threshold"):
            if not isinstance(getattr(self, key), dict):
                raise ValueError(f"config key '{key}': expected a mapping of category -> value, got "
                                 f"{_short(getattr(self, key))}")
            if len(getattr(self, key)) > 1000:
                raise ValueError(f"config key '{key}': {len(getattr(self, key))} categories, expected at most 1000")
        for key in ("merge_threshold", "symmetry_threshold"):
            for cat, v in getattr(self, key).items():
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                    raise ValueError(f"config key '{key}': {_short(cat)} -> {_short(v)}, expected a finite number >= 0")
        for cat, k in self.kappa_min_by_category.items():
            if not isinstance(k, int) or not 1 <= k <= self.kappa_max:
                raise ValueError(
                    f"config key 'kappa_min_by_category': {_short(cat)} -> {_short(k)}, expected an integer in "
                    f"[1, kappa_max={self.kappa_max}]"
                )
        if self.num_neighbours > self.num_points or self.num_centres > self.num_points:
            raise ValueError(
                f"config: num_centres ({self.num_centres}) and num_neighbours ({self.num_neighbours}) "
                f"must not exceed num_points ({self.num_points})"
            )
        return self

    # ------------------------------------------------------------------------------------------------
    def kappa_min_for(self, category: str | None) -> int:
        """kappa_min for `category` (the paper uses 10 for chairs, 7 otherwise)."""
        return int(self.kappa_min_by_category.get(category, self.kappa_min)) if category else self.kappa_min

    def merge_threshold_for(self, category: str | None) -> float:
        """theta_merge for `category`."""
        return float(self.merge_threshold.get(category, self.default_merge_threshold))

    def symmetry_threshold_for(self, category: str | None) -> float:
        """theta_sym for `category` (the paper: 5e-4, 1e-3 for tables)."""
        return float(self.symmetry_threshold.get(category, self.default_symmetry_threshold))

    # ------------------------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return copy.deepcopy(dataclasses.asdict(self))

    @classmethod
    def from_dict(cls, values: dict[str, Any], source: str = "config") -> "Config":
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(map(str, set(values) - known))
        if unknown:
            more = f" and {len(unknown) - 5} more" if len(unknown) > 5 else ""
            raise ValueError(f"{source}: unknown config key(s) {_short(unknown[:5])}{more}; known keys are "
                             f"{sorted(known)}")
        if source == "config":
            return cls(**values)
        try:
            return cls(**values)
        except ValueError as e:  # name the file the values came from
            raise ValueError(f"{source}: {e}") from None

    def replace(self, **changes: Any) -> "Config":
        return Config.from_dict({**self.to_dict(), **changes})

    def override(self, assignments: list[str] | tuple[str, ...]) -> "Config":
        """Apply command-line overrides such as ``["epochs=10", "schedule=linear"]``."""
        changes: dict[str, Any] = {}
        types = {f.name: f for f in dataclasses.fields(self)}
        for item in assignments:
            if "=" not in item:
                raise ValueError(f"override {_short(item)}: expected key=value")
            key, raw = item.split("=", 1)
            key = key.strip()
            if key not in types:
                raise ValueError(f"override {_short(item)}: unknown config key {_short(key)}; known keys are "
                                 f"{sorted(types)}")
            changes[key] = _parse_value(key, raw.strip(), getattr(self, key))
        if "epochs" in changes and "steps" not in changes:
            changes["steps"] = 0  # naming an epoch count asks for the epoch budget
        return self.replace(**changes)

    def save(self, path: str | Path) -> None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        if path.suffix in (".yaml", ".yml"):
            import yaml

            text = yaml.safe_dump(self.to_dict(), sort_keys=False)
        elif path.suffix == ".json":
            text = json.dumps(self.to_dict(), indent=2)
        else:
            raise ValueError(f"{path}: expected a .yaml, .yml or .json file")
        from fine2coarse.files import atomic_write_text

        atomic_write_text(path, text)

    @classmethod
    def load(cls, path: str | Path) -> "Config":
        """A saved YAML or JSON config. Untrusted files are read with bounds: at most MAX_FILE_BYTES, nesting at most
        MAX_DEPTH deep, no YAML anchors or aliases (a few hundred bytes of aliases expand to gigabytes)."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no such config file")
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ValueError(f"{path}: {size} bytes, expected a config file of at most {MAX_FILE_BYTES} bytes")
        text = path.read_text(errors="replace")
        if path.suffix in (".yaml", ".yml"):
            import yaml

            try:
                _check_yaml_events(yaml.parse(text, Loader=yaml.SafeLoader), path)
                values = yaml.safe_load(text)
            except yaml.YAMLError as e:
                mark = getattr(e, "problem_mark", None)
                where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
                why = getattr(e, "problem", None) or str(e).splitlines()[0]
                raise ValueError(f"{path}: not valid YAML{where} ({why}); expected a mapping of config keys") from None
        elif path.suffix == ".json":
            try:
                values = json.loads(text)
            except json.JSONDecodeError as e:
                raise ValueError(f"{path}: not valid JSON at line {e.lineno}, column {e.colno} ({e.msg}); "
                                 "expected an object of config keys") from None
            except RecursionError:
                raise ValueError(f"{path}: nested deeper than {MAX_DEPTH} levels; expected an object of config "
                                 "keys") from None
            _check_depth(values, path)
        else:
            raise ValueError(f"{path}: expected a .yaml, .yml or .json file")
        if not isinstance(values, dict):
            raise ValueError(f"{path}: expected a mapping of config keys, got {type(values).__name__}")
        return cls.from_dict(values, source=str(path))


MAX_FILE_BYTES = 1 << 20  # a config is a few kB
MAX_DEPTH = 8  # a config is a mapping of values and of category -> value mappings


def _check_yaml_events(events, path) -> None:
    """Refuse YAML anchors and aliases and nesting deeper than MAX_DEPTH, before anything is built."""
    import yaml

    depth = 0
    for ev in events:
        if isinstance(ev, yaml.AliasEvent) or getattr(ev, "anchor", None):
            mark = ev.start_mark
            raise ValueError(f"{path}: YAML anchor or alias at line {mark.line + 1}, column {mark.column + 1}; "
                             "expected plain values (a config needs no references)")
        if isinstance(ev, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            depth += 1
            if depth > MAX_DEPTH:
                raise ValueError(f"{path}: nested deeper than {MAX_DEPTH} levels; expected a mapping of config keys")
        elif isinstance(ev, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            depth -= 1


def _check_depth(value, path) -> None:
    stack = [(value, 1)]
    while stack:
        v, d = stack.pop()
        if isinstance(v, (dict, list)):
            if d > MAX_DEPTH:
                raise ValueError(f"{path}: nested deeper than {MAX_DEPTH} levels; expected an object of config keys")
            stack += [(x, d + 1) for x in (v.values() if isinstance(v, dict) else v)]


def _short(value, limit: int = 60) -> str:
    """repr of a value, bounded in depth, items and characters: an error message never repeats a huge value (nor
    expands one whose parts are shared many times over)."""
    import reprlib

    r = reprlib.Repr()
    r.maxlevel, r.maxlist, r.maxtuple, r.maxdict, r.maxset, r.maxstring, r.maxother = 3, 5, 5, 5, 5, limit, limit
    text = r.repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


_TYPES = {f.name: f.type for f in dataclasses.fields(Config)}
for _name, _t in list(_TYPES.items()):
    _TYPES[_name] = {"int": int, "float": float, "str": str, "dict": dict}.get(str(_t), _t)


def assigned_keys(assignments: list[str] | tuple[str, ...]) -> set[str]:
    """The config keys that overrides in `Config.override`'s syntax (``["epochs=10", ...]``) name."""
    return {item.split("=", 1)[0].strip() for item in assignments}


def _fmt_range(lo, hi) -> str:
    return f"[{'-inf' if lo is None else lo}, {'inf' if hi is None else hi}]"


def _parse_value(key: str, raw: str, current: Any) -> Any:
    try:
        if isinstance(current, bool):
            return raw.lower() in ("1", "true", "yes", "on")
        if isinstance(current, int):
            return int(raw)
        if isinstance(current, float):
            return float(raw)
        if isinstance(current, dict):
            value = json.loads(raw)
            if not isinstance(value, dict):
                raise ValueError
            return value
    except ValueError:
        kind = "a JSON object" if isinstance(current, dict) else type(current).__name__
        raise ValueError(f"override {_short(key + '=' + raw)}: expected {kind}") from None
    return raw


# -------------------------------------------------------------------------------------------------
# Presets. `paper` is exactly the paper; `cpu` trains one category of data_samples/ on 2 CPU cores in
# minutes; `smoke` runs in seconds for tests.
PRESETS: dict[str, dict[str, Any]] = {
    "paper": {},
    # cpu: one category in minutes on a CPU; the paper's value in brackets (evidence: docs/results.md#the-cpu-preset)
    "cpu": dict(
        num_points=1024,  # |X_S| fed to the encoder (2048)
        num_volume_points=1024,  # |X_V| for L_vol (2048)
        num_centres=64,  # FPS patch centres (128)
        num_neighbours=16,  # neighbours per patch (32)
        width=64,  # token width (128)
        patch_hidden=64,  # patch PointNet width (256)
        encoder_layers=2,  # ViT 1 layers (6)
        decoder_layers=2,  # ViT 2 layers (6)
        kappa_max=32,  # cuboid latents at the start (128); from scratch on a small collection use 2 kappa_min
        primitive_samples=1024,  # cuboid samples in all (4096)
        x_to_p_distance="analytic",  # exact point-cuboid distance, ~10x cheaper on CPU (benchmarks/bench_train.py)
        lambda_abs=0.03,  # (1e-3) the count follows Gamma in a short run only with a stronger L_abs
        schedule_span=0.5,  # (1.0) Gamma reaches kappa_min half-way, the rest of the run settles the final cuboids
        latent_init_std=1.0,  # (0.02) distinct initial latents: no input-independent template
        epochs=500,  # only for `--set epochs=N`, which switches back to an epoch budget
        steps=4000,  # the budget: optimisation steps, so a collection of any size trains in about 5 min on one core
        warmup_steps=40,  # linear warm-up of the learning rate
        batch_size=4,  # (16) more steps per epoch at about the same cost per epoch
        warmup_epochs=5,  # the warm-up of an epoch budget
        kappa_min_by_category={"chair": 8},  # (10) the procedural chairs have fewer parts than ShapeNet's
    ),
    "smoke": dict(
        num_points=256,
        num_volume_points=256,
        num_centres=16,
        num_neighbours=8,
        width=32,
        patch_hidden=32,
        encoder_layers=1,
        decoder_layers=1,
        heads=2,
        kappa_max=12,
        kappa_min=3,
        kappa_min_by_category={},
        primitive_samples=192,
        lambda_abs=0.3,
        epochs=4,
        batch_size=4,
        warmup_epochs=1,
    ),
}


def preset(name: str) -> Config:
    """The named preset as a Config: one of `paper`, `cpu`, `smoke`."""
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; allowed presets are {sorted(PRESETS)}")
    return Config(**copy.deepcopy(PRESETS[name]))


def resolve(spec: str | Path) -> Config:
    """A preset name or a path to a saved YAML/JSON config."""
    spec = str(spec)
    if spec in PRESETS:
        return preset(spec)
    return Config.load(spec)
