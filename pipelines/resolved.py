"""A sweep config with what it names read once: the value the sweep, the live episodes and the env are built from.

    from pipelines.resolved import resolve
    world = resolve(config)          # reads the scenario pack, finds (or makes) the humans
    world.scenario.name, world.humans.ids
    world.objects()                  # the occluders the scenario draws from: loaded at most once per process

`SweepConfig` stays plain data (sections and the paths they name); everything that reads a file
starts here, at the top of a command, and the lower layers take the resolved value or the
settings it builds (`stage_settings`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from pipelines.assets.humans import HumanPack
from pipelines.assets.occluder import Occluder
from pipelines.assets.scenarios import ScenarioPack, scenario_objects
from pipelines.config import SweepConfig, resolve_scenario
from pipelines.sim.staging import StageSettings

_OBJECTS: dict[tuple, dict[str, Occluder]] = {}  # (scenario, objects dir, seed) -> occluders, per process


@dataclass(frozen=True)
class ResolvedConfig:
    config: SweepConfig
    scenario: ScenarioPack
    humans: HumanPack  # a pack, or generated identities already made

    def objects(self) -> dict[str, Occluder]:
        """The occluders of the scenario (OBJECT_SOURCES[scenario.source]); loaded once per process, never pickled."""
        folder, seed = self.config.objects_dir(), self.config.dataset.seed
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

        return GeneratedHumans(config.machine_cache_dir() / "humans", config.humans).ensure(progress)
    return HumanPack(config.humans_dir())


def resolve(config: SweepConfig, progress=None, humans: HumanPack | None = None) -> ResolvedConfig:
    """`config` with its scenario pack read and its humans found (made, for generated ones; `progress`: a tqdm bar)."""
    return ResolvedConfig(config, resolve_scenario(config), humans or resolve_humans(config, progress))
