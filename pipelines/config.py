"""Sweep configuration: TOML files parsed into frozen dataclasses.

    from pipelines.config import load_config
    config = load_config("configs/smoke.toml", overrides=["engine.workers=1"])

Defaults equal the method of docs/method.md (20x20 grid, 2 cm, 2.0 m, camera straight
ahead). Unknown keys and bad values raise ConfigError naming the key, the value and
what is allowed, before any rendering starts. A config is plain data: what it names (the scenario
pack, the humans, the occluders) is read by pipelines.resolved.resolve, once, at the top of a command.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import os
from dataclasses import dataclass, field
from typing import Any

from core.engines import ENGINES
from core.errors import UserError
from core.tomlfile import Override, build_dataclass, parse_override, read_toml
from pipelines.face.backends import BACKENDS, DEVICES, PYRAMIDS, RUNTIMES
from pipelines.face.observe import FACE_BOX_SIZE
from pipelines.sections import (
    AssetSection,
    CameraSection,
    DatasetSection,
    EngineSection,
    FaceSection,
    GallerySection,
    GridSection,
    HumanSection,
    OutputSection,
    SceneSection,
    SplitSection,
    out_of_bounds,
)
from pipelines.sim.render import OCCLUSIONS
from pipelines.versions import ADDED_LATER, with_version_defaults

HUMANS_ENV = "ACTIVEFACE_HUMANS"
GENERATED, PACK = "anny", "pack"  # assets.humans: generated identities, or the thesis pack at its usual places
CACHE_ENV = "ACTIVEFACE_CACHE"


class ConfigError(UserError, ValueError):
    """A configuration key or value is invalid (the message names it and the fix)."""

    def __init__(self, message: str, key: str | None = None):
        super().__init__(message)
        self.key = key  # the dotted config key at fault, when there is one


@dataclass(frozen=True)
class SweepConfig:
    dataset: DatasetSection = field(default_factory=DatasetSection)
    splits: SplitSection = field(default_factory=SplitSection)
    grid: GridSection = field(default_factory=GridSection)
    camera: CameraSection = field(default_factory=CameraSection)
    scene: SceneSection = field(default_factory=SceneSection)
    face: FaceSection = field(default_factory=FaceSection)
    gallery: GallerySection = field(default_factory=GallerySection)
    assets: AssetSection = field(default_factory=AssetSection)
    humans: HumanSection = field(default_factory=HumanSection)
    output: OutputSection = field(default_factory=OutputSection)
    engine: EngineSection = field(default_factory=EngineSection)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def recipe(self, scenario) -> dict[str, Any]:
        """The part of the config that changes the data (what the version hash covers), with the `scenario` pack it names
        (pipelines.resolved.ResolvedConfig.recipe reads it once)."""
        recipe = self.to_dict()
        for section in ("assets", "output", "engine"):
            recipe.pop(section)
        for (section, key), left_out in ADDED_LATER.items():  # keys added later count only when they change the data
            if recipe[section][key] == left_out:
                recipe[section].pop(key)
        if self.generated_humans():  # pack duplicates do not apply to generated identities
            recipe["splits"].pop("known_duplicates")
        else:  # a pack's versions keep the ids they had before generated humans existed
            recipe.pop("humans")
        recipe["scene"]["pack"] = scenario.to_dict()
        return recipe

    def generated_humans(self) -> bool:
        return self.assets.humans == GENERATED


# Measured by benchmarks/window.py on default scenes (results/window.json): the detector's box is at
# most FACE_BOX_SIZE projected face heights wide (1.20) and its centre typically within FACE_BOX_OFFSET
# (median 0.04, max 0.16); with them crop_reach() gives 1.23 for the default crop, the measured maximum.
# FACE_HEIGHT_MAX bounds the pack's faces (0.15-0.16 m chin to brow).
FACE_BOX_OFFSET, FACE_HEIGHT_MAX = 0.1, 0.2


def crop_reach(face: "FaceSection") -> float:
    """How far the saved crop reaches from the projected face centre, in face heights (see crop_box)."""
    aspect = max(face.crop_height / face.crop_width, face.crop_width / face.crop_height)
    return FACE_BOX_OFFSET + 0.5 * FACE_BOX_SIZE * (1 + 2 * face.crop_margin) * aspect


def window_pixels(config: "SweepConfig") -> float:
    """Side of the render window in pixels for the largest face at the nearest camera distance."""
    focal = (config.camera.height / 2.0) / math.tan(math.radians(config.camera.fovy) / 2.0)
    return config.camera.window_scale * FACE_HEIGHT_MAX * focal / min(config.grid.distance, config.gallery.distance)


AIMS = ("straight", "face")
WINDOWS = ("face", "full")
ROI_SCALE_MIN = 1.42  # twice the detector box's reach, 0.708 face heights (benchmarks/results/window.json)


def validate(config: SweepConfig) -> SweepConfig:
    """Check value ranges and choices; raise ConfigError with the key and the fix. Reads no file: what the config
    names (the scenario pack, the humans) is checked where it is read (pipelines.resolved)."""
    c = config
    bounds = [hit for f in dataclasses.fields(c) for hit in out_of_bounds(getattr(c, f.name), f.name)]
    if bounds:  # declared on the fields (pipelines/sections.py), checked before the relations below read them
        key, value, allowed = bounds[0]
        raise ConfigError(f"config key {key!r}: value {value!r} is invalid; must be {allowed}", key)
    checks = [  # choices and relations between keys
        ("grid.aim", lambda: c.grid.aim in AIMS, f"one of {list(AIMS)}"),
        ("camera.near", lambda: 0 < c.camera.near < c.camera.far, "> 0 and below camera.far"),
        ("camera.window", lambda: c.camera.window in WINDOWS, f"one of {list(WINDOWS)}"),
        ("scene.scale_jitter", lambda: 0 <= c.scene.scale_jitter < 1, "in [0, 1)"),
        ("face.backend", lambda: c.face.backend in BACKENDS, f"one of {list(BACKENDS)}"),
        ("face.runtime", lambda: c.face.runtime in RUNTIMES, f"one of {list(RUNTIMES)}"),
        ("face.occlusion", lambda: c.face.occlusion in OCCLUSIONS, f"one of {list(OCCLUSIONS)}"),
        ("face.pyramid", lambda: c.face.pyramid in PYRAMIDS, f"one of {list(PYRAMIDS)}"),
        ("camera.window_scale", lambda: c.camera.window_scale >= 2 * crop_reach(c.face),
         lambda: f">= {2 * crop_reach(c.face):.2f}, so that the window holds the {c.face.crop_height}x{c.face.crop_width} crop "
         f"with face.crop_margin {c.face.crop_margin} (or lower the margin)"),
        ("camera.window_scale", lambda: window_pixels(c) <= min(c.camera.width, c.camera.height),
         lambda: f"small enough that the window ({window_pixels(c):.0f} px for a {FACE_HEIGHT_MAX} m face at "
         f"{min(c.grid.distance, c.gallery.distance)} m) fits the {c.camera.width}x{c.camera.height} frame"),
        ("face.roi_scale", lambda: ROI_SCALE_MIN <= c.face.roi_scale <= c.camera.window_scale,
         f"between {ROI_SCALE_MIN} (the detector box reaches 0.71 face heights) and camera.window_scale {c.camera.window_scale}"),
        ("splits", lambda: c.splits.train_scenes + c.splits.val_scenes + c.splits.test_scenes > 0, "at least one scene in some split"),
        ("engine.kind", lambda: c.engine.kind in ENGINES, f"one of {list(ENGINES)}"),
        ("engine.device", lambda: c.engine.device in DEVICES, f"one of {list(DEVICES)}"),
        ("dataset.name", lambda: c.dataset.name.replace("-", "").replace("_", "").isalnum(), "letters, digits, '-' and '_'"),
        ("dataset.version", lambda: _is_semver(c.dataset.version), "a semantic version like 1.0.0"),
    ]
    for key, ok, allowed in checks:  # in order, each check only once those before it hold
        if not ok():
            allowed = allowed() if callable(allowed) else allowed
            raise ConfigError(f"config key {key!r}: value {_lookup(c, key)!r} is invalid; must be {allowed}", key)
    return config


def _is_semver(text: str) -> bool:
    parts = text.split(".")
    return len(parts) == 3 and all(p.isdigit() for p in parts)


def _lookup(config: SweepConfig, key: str) -> Any:
    value: Any = config
    for part in key.split("."):
        value = getattr(value, part)
    return dataclasses.asdict(value) if dataclasses.is_dataclass(value) else value


def config_from_dict(data: dict[str, Any], overrides: list[Override] | None = None) -> SweepConfig:
    """A config stored as a dict (e.g. info.json's `config`), with overrides, validated (no file is read). Keys it
    leaves out take the values of its dataset.version (pipelines/versions.py)."""
    data = copy.deepcopy(data)
    for text in overrides or []:
        keys, value = parse_override(text, ConfigError)
        node = data
        for part in keys[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ConfigError(f"override {text!r}: {part!r} is not a section")
        node[keys[-1]] = value
    return validate(build_dataclass(SweepConfig, with_version_defaults(data), "", ConfigError))


def load_config(path: str | os.PathLike | None = None, overrides: list[Override] | None = None) -> SweepConfig:
    """Parse a TOML file (or the defaults) plus `section.key=value` overrides, then validate. What the config names
    (the scenario pack, the humans) is read by pipelines.resolved.resolve, at the top of every command."""
    data = {} if path is None else read_toml(path, ConfigError, "config file", "configs/default.toml")
    try:
        return config_from_dict(data, overrides)
    except ConfigError as exc:  # name the file, unless the bad value came from an override
        if path is None or exc.key is not None and exc.key in {".".join(parse_override(o, ConfigError)[0]).strip() for o in overrides or []}:
            raise
        raise ConfigError(f"{path}: {exc}", exc.key) from exc
