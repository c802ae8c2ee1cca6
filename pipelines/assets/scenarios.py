"""Scenario packs: what occludes the face and how it is placed, as small TOML files.

    from pipelines.assets.scenarios import load_scenario, registered
    sorted(registered())                           # ['indoor', 'over_the_shoulder', 'urban']: configs/scenarios/*.toml
    pack = load_scenario("urban")                  # a registered name ...
    pack = load_scenario("my_packs/alley.toml")    # ... or a user-defined file
    objects = scenario_objects(pack, objects_dir, seed)   # {object_id: Occluder} the pack draws from

`source` says where occluders come from: "pool" (the `make assets` objects), "urban"
(procedural street props generated from the dataset seed) or "humans" (another person
of the same split). `style` says how they stand: "tumble" (random 3-axis rotation, slid
in the face plane), "upright" (on the ground, random heading, slid sideways) or "person"
(on the ground, facing the target, slid sideways).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from core.env import REPO_ROOT
from core.errors import UserError
from core.registry import Registry
from core.seeds import URBAN_PROPS
from core.tomlfile import read_toml
from pipelines.assets.occluder import Occluder
from pipelines.assets.pool import load_pool

SCENARIO_DIR = REPO_ROOT / "configs" / "scenarios"
STYLES = ("tumble", "upright", "person")


class ScenarioError(UserError, ValueError):
    """A scenario pack is unknown or invalid (the message names it and the fix)."""


@dataclass(frozen=True)
class ScenarioPack:
    name: str
    source: str
    style: str
    description: str = ""
    occluders: int = 1
    occlusion_range: tuple[float, float] = (0.1, 0.7)  # target occlusion seen from the grid centre
    distance_range: tuple[float, float] = (0.4, 1.2)  # occluder distance in front of the face (m)
    props: int = 60  # urban: procedural props generated (then split train/val like the pool)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @property
    def hash(self) -> str:
        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()[:16]


def registered() -> dict[str, Path]:
    """The scenario pack registry: a pack is registered by adding configs/scenarios/<name>.toml."""
    return {p.stem: p for p in sorted(SCENARIO_DIR.glob("*.toml"))}


def make_scenario(data: dict, source: str) -> ScenarioPack:
    fields = {f.name: f for f in dataclasses.fields(ScenarioPack)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ScenarioError(f"{source}: unknown key {unknown[0]!r}; valid keys: {sorted(fields)}")
    for key in ("name", "source", "style"):
        if key not in data:
            raise ScenarioError(f"{source}: missing key {key!r}")
    values = dict(data)
    for key in ("occlusion_range", "distance_range"):
        if key in values:
            pair = values[key]
            if not (isinstance(pair, list) and len(pair) == 2 and all(isinstance(v, (int, float)) for v in pair)):
                raise ScenarioError(f"{source}: {key} = {pair!r} must be a list of two numbers [lo, hi]")
            values[key] = (float(pair[0]), float(pair[1]))
    pack = ScenarioPack(**values)
    checks = [
        ("source", pack.source in OBJECT_SOURCES, f"one of {list(OBJECT_SOURCES)}"),
        ("style", pack.style in STYLES, f"one of {list(STYLES)}"),
        ("occluders", isinstance(pack.occluders, int) and 0 <= pack.occluders <= 8, "an integer in [0, 8]"),
        ("occlusion_range", 0 <= pack.occlusion_range[0] <= pack.occlusion_range[1] <= 1, "[lo, hi] with 0 <= lo <= hi <= 1"),
        ("distance_range", 0 < pack.distance_range[0] <= pack.distance_range[1], "[lo, hi] with 0 < lo <= hi (metres)"),
        ("props", isinstance(pack.props, int) and pack.props >= 2, "an integer >= 2"),
    ]
    for key, ok, allowed in checks:
        if not ok:
            raise ScenarioError(f"{source}: {key} = {getattr(pack, key)!r} is invalid; must be {allowed}")
    return pack


def load_scenario(name_or_path: str) -> ScenarioPack:
    packs = registered()
    if name_or_path in packs:
        path = packs[name_or_path]
    elif name_or_path.endswith(".toml"):
        path = Path(name_or_path)
    else:
        raise ScenarioError(f"unknown scenario {name_or_path!r}; choose one of {sorted(packs)} or pass a pack file (*.toml)")
    return make_scenario(read_toml(path, ScenarioError, "scenario pack", "configs/scenarios/urban.toml"), str(path))


def _pool_objects(pack: ScenarioPack, objects_dir: Path, seed: int) -> dict[str, Occluder]:
    return {o.object_id: o for o in load_pool(objects_dir)}


def _urban_objects(pack: ScenarioPack, objects_dir: Path, seed: int) -> dict[str, Occluder]:
    from pipelines.assets.urban import build_urban  # trimesh (~1 s to import): only where props are built

    return {o.object_id: o for o in build_urban(np.random.default_rng([seed, URBAN_PROPS]), pack.props)}


@dataclass(frozen=True)
class ObjectSource:
    """Where a scenario's occluders come from (its `source`)."""

    objects: Callable[[ScenarioPack, Path, int], dict[str, Occluder]]  # (pack, objects_dir, dataset seed) -> the objects
    catalogued: bool = False  # a pool on disk (`make assets`): its catalogue lists them and its files are hashed
    other_people: bool = False  # the occluders are other people of the split, drawn per scene (no objects)


OBJECT_SOURCES: Registry[ObjectSource] = Registry("object source", {
    "pool": ObjectSource(_pool_objects, catalogued=True),  # the `make assets` objects
    "urban": ObjectSource(_urban_objects),  # street props generated from the dataset seed
    "humans": ObjectSource(lambda pack, objects_dir, seed: {}, other_people=True),  # another person of the split
})


def scenario_objects(pack: ScenarioPack, objects_dir: Path, seed: int) -> dict[str, Occluder]:
    """The occluders a scenario draws from (OBJECT_SOURCES[pack.source]): the asset pool (at `objects_dir`), street
    props generated from the dataset `seed`, or none (other people)."""
    return OBJECT_SOURCES[pack.source].objects(pack, objects_dir, seed)
