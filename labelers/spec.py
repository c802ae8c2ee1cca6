"""Label specs: what a labeling method is, as data (one small TOML file per method).

    from labelers.spec import builtin_specs, load_spec
    specs = builtin_specs()                       # {"ds": LabelSpec(...), "ir": ..., "ss": ..., "ec": ...}
    variant = load_spec("my_ec_zero.toml")        # a user-defined column, e.g. name = "ec_zero"
    variant.hash                                  # lineage: stored with the column

A spec names its rule and parameters; `labelers.rules` interprets every spec, so a new
variant is a new file, not new code.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

from core.errors import UserError
from core.tomlfile import read_toml
from labelers.rules import SOFT_RULES
from schemas.tables import LABEL_KEYS

SPEC_DIR = Path(__file__).resolve().parent / "specs"
MISSING = ("skip", "zero")
# parameters each rule reads (beyond name, rule, smoothing, border, missing)
RULE_PARAMS = {
    "derivative": ("threshold",),
    "integral_ratio": ("window", "threshold"),
    "symmetric": ("window", "sigma", "none_threshold"),
    "estimation_correction": ("window", "sigma", "none_threshold"),
    "plan": ("horizon", "margin"),
}
RULE_KEYS = ("threshold", "window", "sigma", "none_threshold", "horizon", "margin")


class SpecError(UserError, ValueError):
    """A label spec is invalid (the message names the file, key and what is allowed)."""


@dataclass(frozen=True)
class LabelSpec:
    name: str
    rule: str
    smoothing: int = 3  # centred moving-mean width (odd)
    border: int = 3  # label only cells at least this far from every edge
    missing: str = "skip"  # "skip": ignore missing scores; "zero": an undetected view scores 0
    threshold: float | None = None  # ds: |d| <= t -> none; ir: |IR - 1| <= t -> none
    window: int | None = None  # ir: steps each side; ss/ec: maximum steps each side
    sigma: float | None = None  # ss/ec: Gaussian width in steps
    none_threshold: float | None = None  # ss/ec: |before - after| < t -> none
    horizon: int | None = None  # plan: moves of the walk whose first move is the label
    margin: float | None = None  # plan: value margin (score units) within which moves tie and staying wins
    # True: label undetected cells too (needs missing = "zero" and a version swept with face.undetected_crops);
    # None (off) is left out of the hash, so specs without it keep theirs
    label_undetected: bool | None = None

    @property
    def soft(self) -> bool:
        return self.rule in SOFT_RULES

    def to_dict(self) -> dict:
        return {k: v for k, v in dataclasses.asdict(self).items() if v is not None}

    @property
    def hash(self) -> str:
        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()[:16]


def make_spec(data: dict, source: str) -> LabelSpec:
    """Validate a raw mapping into a LabelSpec; every problem names `source` and the key."""
    fields = {f.name for f in dataclasses.fields(LabelSpec)}
    unknown = sorted(set(data) - fields)
    if unknown:
        raise SpecError(f"{source}: unknown key {unknown[0]!r}; valid keys: {sorted(fields)}")
    for key in ("name", "rule"):
        if key not in data:
            raise SpecError(f"{source}: missing key {key!r}")
    name, rule = data["name"], data["rule"]
    if not isinstance(name, str) or not re.fullmatch(r"[a-z][a-z0-9_]{0,31}", name) or name in LABEL_KEYS:
        raise SpecError(f"{source}: name {name!r} must be lower-case letters, digits and '_' (a column name), not a key column")
    if rule not in RULE_PARAMS:
        raise SpecError(f"{source}: rule {rule!r} is unknown; choose one of {list(RULE_PARAMS)}")
    needed = RULE_PARAMS[rule]
    extra = [k for k in RULE_KEYS if k in data and k not in needed]
    if extra:
        raise SpecError(f"{source}: key {extra[0]!r} is not used by rule {rule!r} (it reads {list(needed)})")
    missing = [k for k in needed if k not in data and k != "none_threshold"]
    if missing:
        raise SpecError(f"{source}: rule {rule!r} needs key {missing[0]!r}")
    values = dict(data)
    if rule in SOFT_RULES:
        values.setdefault("none_threshold", 0.0)
    _check(source, "smoothing", values.get("smoothing", 3), int, lambda v: v >= 1 and v % 2 == 1, "an odd integer >= 1")
    _check(source, "border", values.get("border", 3), int, lambda v: 0 <= v <= 49, "an integer in [0, 49]")
    if values.get("missing", "skip") not in MISSING:
        raise SpecError(f"{source}: missing {values.get('missing')!r} is invalid; choose one of {list(MISSING)}")
    if "threshold" in values:
        _check(source, "threshold", values["threshold"], float, lambda v: 0 <= v <= 1000, "a finite number in [0, 1000]")
    if "window" in values:
        _check(source, "window", values["window"], int, lambda v: 1 <= v <= 20, "an integer in [1, 20]")
    if "sigma" in values:
        _check(source, "sigma", values["sigma"], float, lambda v: 0 < v <= 100, "a finite number in (0, 100]")
    if "none_threshold" in values:
        _check(source, "none_threshold", values["none_threshold"], float, lambda v: 0 <= v <= 1, "a number in [0, 1]")
    if "horizon" in values:
        _check(source, "horizon", values["horizon"], int, lambda v: 1 <= v <= 50, "an integer in [1, 50]")
    if "margin" in values:
        _check(source, "margin", values["margin"], float, lambda v: 0 <= v <= 1, "a number in [0, 1]")
    for key in ("threshold", "sigma", "none_threshold", "margin"):
        if key in values:
            values[key] = float(values[key])
    if "label_undetected" in values:
        if not isinstance(values["label_undetected"], bool):
            raise SpecError(f"{source}: label_undetected = {values['label_undetected']!r} is invalid; must be true or false")
        if values["label_undetected"] and values.get("missing", "skip") != "zero":
            raise SpecError(f"{source}: label_undetected = true needs missing = \"zero\" (an undetected cell scores 0)")
        values["label_undetected"] = values["label_undetected"] or None
    return LabelSpec(**values)


def _check(source: str, key: str, value, kind: type, ok, allowed: str) -> None:
    is_kind = isinstance(value, (int, float)) and math.isfinite(value) if kind is float else isinstance(value, int)
    if isinstance(value, bool) or not is_kind or not ok(value):
        raise SpecError(f"{source}: {key} = {value!r} is invalid; must be {allowed}")


def check_fits_grid(spec: LabelSpec, cols: int, rows: int, source: str) -> None:
    """A border must leave interior cells to label on a cols x rows grid."""
    if 2 * spec.border >= min(cols, rows):
        raise SpecError(f"{source}: border = {spec.border} leaves no interior cell on this version's {cols}x{rows} grid; "
                        f"use a border below {(min(cols, rows) + 1) // 2}")


def load_spec(path: str | Path) -> LabelSpec:
    return make_spec(read_toml(path, SpecError, "label spec", "labelers/specs/ec.toml"), str(path))


BUILTIN = ("ds", "ir", "ss", "ec", "plan")  # the four thesis methods in their documented order, then the exact plan


def builtin_specs() -> dict[str, LabelSpec]:
    """The built-in methods, in their documented order."""
    return {name: load_spec(SPEC_DIR / f"{name}.toml") for name in BUILTIN}


def select_specs(method: str | None, spec_files: list[str]) -> dict[str, LabelSpec]:
    """The specs a labels run makes: `method` ("all", or a comma list of built-in names; None with no files: all) and
    the variant spec files, by name; a variant may not reuse a built-in's name with other fields."""
    builtin = builtin_specs()
    chosen = {}
    if method is None and not spec_files:
        method = "all"
    if method is not None:
        names = list(builtin) if method == "all" else [m.strip() for m in method.split(",") if m.strip()]
        if not names:
            raise SpecError(f"--method {method!r} names no method; choose 'all' or from {list(builtin)}")
        for name in names:
            if name not in builtin:
                raise SpecError(f"unknown method {name!r}; choose 'all' or from {list(builtin)}, or pass --spec FILE for a variant")
            chosen[name] = builtin[name]
    for path in spec_files:
        spec = load_spec(path)
        if spec.name in builtin and spec != builtin[spec.name]:
            raise SpecError(f"{path}: name {spec.name!r} is a built-in method; give the variant its own name (e.g. {spec.name}_zero)")
        chosen[spec.name] = spec
    return chosen
