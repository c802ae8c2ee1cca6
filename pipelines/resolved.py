"""A sweep config with what it names read once: the value the sweep, the live episodes and the env are built from.

    from pipelines.resolved import resolve
    world = resolve(config)          # reads the scenario pack, finds (or makes) the humans
    world.scenario.name, world.humans.ids
    world.objects()                  # the occluders the scenario draws from: loaded at most once per process
    resolve(config, scenario=version.scenario)   # a version's own copy of its pack: no scenario file is read

`SweepConfig` stays plain data (sections and the paths they name); everything that reads a file or
the environment starts here, at the top of a command (the folders below, the scenario pack, the
humans), and the lower layers take the resolved value or the settings it builds (`stage_settings`).
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from core.env import REPO_ROOT
from pipelines.assets.humans import HumanPack
from pipelines.assets.occluder import Occluder
from pipelines.assets.scenarios import ScenarioError, ScenarioPack, load_scenario, make_scenario, scenario_objects
from pipelines.config import CACHE_ENV, HUMANS_ENV, PACK, ConfigError, SweepConfig
from pipelines.face.gallery import GallerySettings
from pipelines.sim.staging import StageSettings
from schemas.info import DatasetError

_OBJECTS: dict[tuple, dict[str, Occluder]] = {}  # (scenario, objects dir, seed) -> occluders, per process


# ---------------------------------------------------------------- the folders a config names
def resolve_path(value: str) -> Path:
    """A config's path: `~` expanded, relative to the working directory."""
    path = Path(value).expanduser()
    return path if path.is_absolute() else Path.cwd() / path


def cache_dir(config: SweepConfig) -> Path:
    """assets.cache, else $ACTIVEFACE_CACHE, else <repo>/.cache: the occluder pool's folder (built by `make assets`)."""
    if config.assets.cache:
        return resolve_path(config.assets.cache)
    return Path(os.environ.get(CACHE_ENV) or REPO_ROOT / ".cache").expanduser()


def machine_cache_dir(config: SweepConfig) -> Path:
    """Where generated humans and gallery embeddings are kept: named by what they are made from, so every
    checkout on a machine shares them ($XDG_CACHE_HOME/activeface, else ~/.cache/activeface), unless
    assets.cache or $ACTIVEFACE_CACHE name one folder for everything."""
    if config.assets.cache or os.environ.get(CACHE_ENV):
        return cache_dir(config)
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache").expanduser() / "activeface"


def humans_dir(config: SweepConfig) -> Path:
    """The folder of a human pack (generated humans: their cache folder)."""
    if config.generated_humans():
        from pipelines.assets.generated import GeneratedHumans

        return GeneratedHumans(machine_cache_dir(config) / "humans", config.humans).root
    if config.assets.humans not in ("", PACK):  # "": how versions made before generated humans say "pack"
        return resolve_path(config.assets.humans)
    if os.environ.get(HUMANS_ENV):
        return Path(os.environ[HUMANS_ENV]).expanduser()
    return REPO_ROOT.parent / "shared" / "assets" / "humans"


def objects_dir(config: SweepConfig) -> Path:
    return resolve_path(config.assets.objects) if config.assets.objects else cache_dir(config) / "objects"


def output_root(config: SweepConfig) -> Path:
    return resolve_path(config.output.root)


def gallery_settings(config: SweepConfig) -> GallerySettings:
    splits = dataclasses.replace(config.splits, known_duplicates=()) if config.generated_humans() else config.splits
    return GallerySettings(config.camera, config.face, config.gallery, splits, machine_cache_dir(config))


# ---------------------------------------------------------------- what it names, read
def resolve_scenario(config: SweepConfig, pack: ScenarioPack | None = None) -> ScenarioPack:
    """The scenario pack `scene.scenario` names, read from its file (or `pack`, a version's own copy, checked
    against the config but not read again); a bad name, file or range is a ConfigError on that key."""
    if pack is None:
        try:
            pack = load_scenario(config.scene.scenario)
        except ScenarioError as exc:
            raise ConfigError(f"config key 'scene.scenario': {exc}", "scene.scenario") from exc
    if pack.distance_range[1] >= config.grid.distance:
        raise ConfigError(f"scenario {pack.name!r}: distance_range {list(pack.distance_range)} must stay below grid.distance "
                          f"{config.grid.distance}", "scene.scenario")
    return pack


def version_scenario(info) -> ScenarioPack | None:
    """The scenario pack a version recorded in its info.json (schemas.info.ScenarioInfo), checked against its hash;
    None for a version made before packs were recorded (its config's scene.scenario file is read instead)."""
    if info.scenario is None:
        return None
    record = info.scenario
    try:
        pack = make_scenario(record.pack, f"info.json scenario {record.name!r}") if isinstance(record.pack, dict) else None
    except ScenarioError as exc:
        raise DatasetError(f"{exc}; the version is corrupt, rebuild it (make dataset)") from exc
    if pack is None or pack.hash != record.hash or pack.name != record.name:
        raise DatasetError(f"info.json scenario {record.name!r}: its pack does not match its hash {record.hash}; the version is "
                           "corrupt, rebuild it (make dataset)")
    return pack


@dataclass(frozen=True)
class ResolvedConfig:
    config: SweepConfig
    scenario: ScenarioPack
    humans: HumanPack  # a pack, or generated identities already made

    def objects(self) -> dict[str, Occluder]:
        """The occluders of the scenario (OBJECT_SOURCES[scenario.source]); loaded once per process, never pickled."""
        folder, seed = objects_dir(self.config), self.config.dataset.seed
        key = (self.scenario, str(folder), seed)
        if key not in _OBJECTS:
            _OBJECTS[key] = scenario_objects(self.scenario, folder, seed)
        return _OBJECTS[key]

    def recipe(self) -> dict[str, Any]:
        """What the version hash covers: the config's recipe with the scenario pack it names."""
        return self.config.recipe(self.scenario)

    def stage_settings(self) -> StageSettings:
        config = self.config
        return StageSettings(self.scenario, self.humans, config.grid, config.camera, config.scene)


def resolve_humans(config: SweepConfig, progress=None) -> HumanPack:
    """The humans, ready to load: generated ones are made first where the cache lacks them."""
    if config.generated_humans():
        from pipelines.assets.generated import GeneratedHumans

        return GeneratedHumans(machine_cache_dir(config) / "humans", config.humans).ensure(progress)
    return HumanPack(humans_dir(config))


def resolve(config: SweepConfig, progress=None, humans: HumanPack | None = None, scenario: ScenarioPack | None = None) -> ResolvedConfig:
    """`config` with its scenario pack read (or `scenario`, a version's own copy) and its humans found (made, for
    generated ones; `progress`: a tqdm bar)."""
    return ResolvedConfig(config, resolve_scenario(config, scenario), humans or resolve_humans(config, progress))
