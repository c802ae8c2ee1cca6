"""Sweep configuration: TOML files parsed into frozen dataclasses.

    from pipelines.config import load_config
    config = load_config("configs/smoke.toml", overrides=["engine.workers=1"])

Defaults equal the method of docs/method.md (20x20 grid, 2 cm, 2.0 m, camera straight
ahead). Unknown keys and bad values raise ConfigError naming the key, the value and
what is allowed, before any rendering starts.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from core.engines import ENGINES
from core.env import REPO_ROOT
from core.errors import UserError
from core.tomlfile import Override, build_dataclass, parse_override, read_toml
from pipelines.assets.scenarios import ScenarioError, load_scenario
from pipelines.face.backends import BACKENDS, RUNTIMES
from pipelines.face.observe import FACE_BOX_SIZE

HUMANS_ENV = "ACTIVEFACE_HUMANS"
OPT_IN = (("face", "undetected_crops"),)  # (section, key) of options that are off by default and left out of the recipe
CACHE_ENV = "ACTIVEFACE_CACHE"


class ConfigError(UserError, ValueError):
    """A configuration key or value is invalid (the message names it and the fix)."""

    def __init__(self, message: str, key: str | None = None):
        super().__init__(message)
        self.key = key  # the dotted config key at fault, when there is one


@dataclass(frozen=True)
class DatasetSection:
    name: str = "default"
    version: str = "1.0.0"  # semantic version of the dataset recipe
    seed: int = 0


@dataclass(frozen=True)
class SplitSection:
    train_scenes: int = 12
    val_scenes: int = 4
    test_scenes: int = 0
    val_humans: int = 7  # humans held out for val (test draws from the same held-out pool)
    val_objects: int = 13
    duplicate_distance: float = 0.12  # mean same-view gallery distance below which two humans are one identity
    # Pairs the pack README names as the same face (measured apart by dlib, kept together anyway).
    known_duplicates: tuple[tuple[int, ...], ...] = ((7, 8), (11, 12), (34, 35))


@dataclass(frozen=True)
class GridSection:
    cols: int = 20
    rows: int = 20
    spacing: float = 0.02  # m between neighbouring cells
    distance: float = 2.0  # m from the face to the grid plane
    aim: str = "straight"  # "straight": the drone translates; "face": the camera re-aims at the face


@dataclass(frozen=True)
class CameraSection:
    width: int = 640
    height: int = 480
    fovy: float = 20.0  # vertical field of view, degrees (face box ~90-130 px at 2 m)
    near: float = 0.05  # m; explicit so that close occluders are not clipped
    far: float = 50.0
    # "face": render only a window around the projected face, with an off-centre frustum of the same
    # camera; "full": the whole frame (equivalence checks, debugging).
    window: str = "face"
    # The render window: a square this many projected face heights wide. 2.5: the saved crop reaches at
    # most 1.23 face heights from the projected centre (6 default scenes, 2400 cells:
    # benchmarks/results/window.json); it also holds the detection window and the alignment chip.
    window_scale: float = 2.5


@dataclass(frozen=True)
class SceneSection:
    scenario: str = "indoor"  # a pack of configs/scenarios/ (occluder source, style, ranges) or a *.toml path
    scale_jitter: float = 0.15  # occluder size multiplied by U(1 - j, 1 + j)
    placement_steps: int = 12  # bisection steps when sliding the occluder to the target


@dataclass(frozen=True)
class FaceSection:
    backend: str = "dlib"
    runtime: str = "torch"  # runs dlib's ResNet weights: "torch" (fast, same network) or "dlib" itself
    upsample: int = 0  # HOG pyramid upsampling
    # Detection window: a square this many projected face heights wide around the projected face.
    # The detector box reaches at most 0.71 face heights; HOG cost grows with the area: 1.8 instead of
    # 2.5 detects 4.6 instead of 7.7 ms per cell and 65.7 % instead of 66.7 % of cells
    # (benchmarks.sweep, 3 scenes x 10x10, both paths).
    roi_scale: float = 1.8
    crop_height: int = 160
    crop_width: int = 128
    crop_margin: float = 0.25  # crop = box grown by this fraction on each side
    jpeg_quality: int = 90
    # Opt-in: also store the crops of cells without a detection, cut at the projected face box (their
    # score row gets a key, their sample json says detected: false). Left off, versions keep their ids.
    undetected_crops: bool = False


@dataclass(frozen=True)
class GallerySection:
    distance: float = 2.0
    elevation: float = 15.0  # degrees for the above/below views
    azimuth: float = 20.0  # degrees for the left/right views


@dataclass(frozen=True)
class AssetSection:
    humans: str = ""  # empty: $ACTIVEFACE_HUMANS, else ../shared/assets/humans next to the repo
    objects: str = ""  # empty: <cache>/objects (built by `make assets`)
    cache: str = ""  # empty: $ACTIVEFACE_CACHE, else <repo>/.cache


@dataclass(frozen=True)
class OutputSection:
    root: str = "data"
    shard_max_count: int = 1000
    shard_max_bytes: int = 200_000_000


@dataclass(frozen=True)
class EngineSection:
    kind: str = "local"  # "local" process pool or "ray" (a local instance, or the cluster at RAY_ADDRESS)
    workers: int = 2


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
    output: OutputSection = field(default_factory=OutputSection)
    engine: EngineSection = field(default_factory=EngineSection)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def recipe(self) -> dict[str, Any]:
        """The part of the config that changes the data (what the version hash covers), scenario pack included."""
        recipe = self.to_dict()
        for section in ("assets", "output", "engine"):
            recipe.pop(section)
        for section, key in OPT_IN:  # options added later count only when switched on: older ids stay valid
            if recipe[section][key] is False:
                recipe[section].pop(key)
        recipe["scene"]["pack"] = self.scenario_pack().to_dict()
        return recipe

    def scenario_pack(self):
        return load_scenario(self.scene.scenario)

    # resolved paths
    def humans_dir(self) -> Path:
        if self.assets.humans:
            return _resolve(self.assets.humans)
        if os.environ.get(HUMANS_ENV):
            return Path(os.environ[HUMANS_ENV]).expanduser()
        return REPO_ROOT.parent / "shared" / "assets" / "humans"

    def cache_dir(self) -> Path:
        if self.assets.cache:
            return _resolve(self.assets.cache)
        return Path(os.environ.get(CACHE_ENV) or REPO_ROOT / ".cache").expanduser()

    def objects_dir(self) -> Path:
        return _resolve(self.assets.objects) if self.assets.objects else self.cache_dir() / "objects"

    def output_root(self) -> Path:
        return _resolve(self.output.root)


def _resolve(value: str) -> Path:
    path = Path(value).expanduser()
    return path if path.is_absolute() else Path.cwd() / path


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


def validate(config: SweepConfig) -> SweepConfig:
    """Check value ranges and choices; raise ConfigError with the key and the fix."""
    c = config
    checks = [
        ("grid.cols", lambda: c.grid.cols >= 1, "a positive integer"),
        ("grid.rows", lambda: c.grid.rows >= 1, "a positive integer"),
        ("grid.cols", lambda: c.grid.cols <= 99, "at most 99 (sample keys hold two digits)"),
        ("grid.rows", lambda: c.grid.rows <= 99, "at most 99 (sample keys hold two digits)"),
        ("dataset.seed", lambda: 0 <= c.dataset.seed < 2**32, "an integer in [0, 2**32)"),
        ("grid.spacing", lambda: 0 < c.grid.spacing <= 1, "in (0, 1] metres"),
        ("grid.distance", lambda: 0 < c.grid.distance <= 50, "in (0, 50] metres"),
        ("grid.aim", lambda: c.grid.aim in AIMS, f"one of {list(AIMS)}"),
        ("camera.width", lambda: 32 <= c.camera.width <= 4096, "between 32 and 4096 pixels"),
        ("camera.height", lambda: 32 <= c.camera.height <= 4096, "between 32 and 4096 pixels"),
        ("camera.fovy", lambda: 1 <= c.camera.fovy <= 120, "between 1 and 120 degrees"),
        ("camera.far", lambda: 0 < c.camera.far <= 10_000, "in (0, 10000] metres"),
        ("camera.near", lambda: 0 < c.camera.near < c.camera.far, "> 0 and below camera.far"),
        ("camera.window", lambda: c.camera.window in WINDOWS, f"one of {list(WINDOWS)}"),
        ("scene.scale_jitter", lambda: 0 <= c.scene.scale_jitter < 1, "in [0, 1)"),
        ("scene.placement_steps", lambda: 1 <= c.scene.placement_steps <= 40, "between 1 and 40"),
        ("face.backend", lambda: c.face.backend in BACKENDS, f"one of {list(BACKENDS)}"),
        ("face.runtime", lambda: c.face.runtime in RUNTIMES, f"one of {list(RUNTIMES)}"),
        ("face.upsample", lambda: 0 <= c.face.upsample <= 2, "0, 1 or 2"),
        ("camera.window_scale", lambda: c.camera.window_scale >= 2 * crop_reach(c.face),
         lambda: f">= {2 * crop_reach(c.face):.2f}, so that the window holds the {c.face.crop_height}x{c.face.crop_width} crop "
         f"with face.crop_margin {c.face.crop_margin} (or lower the margin)"),
        ("camera.window_scale", lambda: window_pixels(c) <= min(c.camera.width, c.camera.height),
         lambda: f"small enough that the window ({window_pixels(c):.0f} px for a {FACE_HEIGHT_MAX} m face at "
         f"{min(c.grid.distance, c.gallery.distance)} m) fits the {c.camera.width}x{c.camera.height} frame"),
        ("face.roi_scale", lambda: 1.6 <= c.face.roi_scale <= c.camera.window_scale,
         f"between 1.6 (the detector box reaches 0.71 face heights) and camera.window_scale {c.camera.window_scale}"),
        ("face.crop_height", lambda: 16 <= c.face.crop_height <= 1024, "between 16 and 1024"),
        ("face.crop_width", lambda: 16 <= c.face.crop_width <= 1024, "between 16 and 1024"),
        ("face.crop_margin", lambda: 0 <= c.face.crop_margin <= 1, "in [0, 1]"),
        ("face.jpeg_quality", lambda: 1 <= c.face.jpeg_quality <= 100, "between 1 and 100"),
        ("splits.train_scenes", lambda: c.splits.train_scenes >= 0, ">= 0"),
        ("splits.val_scenes", lambda: c.splits.val_scenes >= 0, ">= 0"),
        ("splits.test_scenes", lambda: c.splits.test_scenes >= 0, ">= 0"),
        ("splits", lambda: c.splits.train_scenes + c.splits.val_scenes + c.splits.test_scenes > 0, "at least one scene in some split"),
        ("splits.val_humans", lambda: c.splits.val_humans >= 1, ">= 1"),
        ("splits.val_objects", lambda: c.splits.val_objects >= 1, ">= 1"),
        ("splits.duplicate_distance", lambda: 0 <= c.splits.duplicate_distance <= 2, "in [0, 2]"),
        ("gallery.distance", lambda: 0 < c.gallery.distance <= 50, "in (0, 50] metres"),
        ("gallery.elevation", lambda: 0 <= c.gallery.elevation <= 80, "in [0, 80] degrees"),
        ("gallery.azimuth", lambda: 0 <= c.gallery.azimuth <= 80, "in [0, 80] degrees"),
        ("output.shard_max_count", lambda: c.output.shard_max_count >= 1, ">= 1"),
        ("output.shard_max_bytes", lambda: c.output.shard_max_bytes >= 1_000_000, ">= 1000000"),
        ("engine.kind", lambda: c.engine.kind in ENGINES, f"one of {list(ENGINES)}"),
        ("engine.workers", lambda: 1 <= c.engine.workers <= 256, "between 1 and 256"),
        ("dataset.name", lambda: c.dataset.name.replace("-", "").replace("_", "").isalnum(), "letters, digits, '-' and '_'"),
        ("dataset.version", lambda: _is_semver(c.dataset.version), "a semantic version like 1.0.0"),
    ]
    for key, ok, allowed in checks:  # in order, each check only once those before it hold
        if not ok():
            allowed = allowed() if callable(allowed) else allowed
            raise ConfigError(f"config key {key!r}: value {_lookup(c, key)!r} is invalid; must be {allowed}", key)
    try:
        pack = config.scenario_pack()
    except ScenarioError as exc:
        raise ConfigError(f"config key 'scene.scenario': {exc}", "scene.scenario") from exc
    if pack.distance_range[1] >= c.grid.distance:
        raise ConfigError(f"scenario {pack.name!r}: distance_range {list(pack.distance_range)} must stay below grid.distance {c.grid.distance}")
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
    """A config stored as a dict (e.g. info.json's `config`), with overrides, validated."""
    data = copy.deepcopy(data)
    for text in overrides or []:
        keys, value = parse_override(text, ConfigError)
        node = data
        for part in keys[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ConfigError(f"override {text!r}: {part!r} is not a section")
        node[keys[-1]] = value
    return validate(build_dataclass(SweepConfig, data, "", ConfigError))


def load_config(path: str | os.PathLike | None = None, overrides: list[Override] | None = None) -> SweepConfig:
    """Parse a TOML file (or the defaults) plus `section.key=value` overrides, then validate."""
    data: dict[str, Any] = {}
    if path is None:
        return config_from_dict(data, overrides)
    data = read_toml(path, ConfigError, "config file", "configs/default.toml")
    try:
        return config_from_dict(data, overrides)
    except ConfigError as exc:  # name the file, unless the bad value came from an override
        if exc.key is not None and exc.key in {".".join(parse_override(o, ConfigError)[0]).strip() for o in overrides or []}:
            raise
        raise ConfigError(f"{path}: {exc}", exc.key) from exc
