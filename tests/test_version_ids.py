"""Dataset version ids stay what they were: the restructuring of issue 13 changed no data contract.

A version id hashes the config recipe (scenario pack included), the human pack, the occluder
pool's catalog content (less the wheel files' own hashes; its entries carry each object's `source_path`, e.g. the literal
"procedural_objects.<builder>" of procedural shapes), the face models and CODEBASE_VERSION.
An id change means existing datasets no longer resolve: bump it on purpose or not at all.
The thesis-pack rows need the thesis pack; where it is absent they skip and say how to get it.
"""

import json

import pytest

from pipelines.config import load_config
from pipelines.dataset import resolve_inputs
from pipelines.resolved import objects_dir
from pipelines.versions import ADDED_LATER, SETTINGS
from tests.conftest import REPO, needs_thesis_pack

V1_0 = 'dataset.version="1.0.0"'  # the configs sweep data version 1.1 now; 1.0 stays one override away (pipelines/versions.py)
PINNED = [  # (config, overrides, version id); the thesis-pack configs keep their recipes from before generated humans
    ("smoke", [V1_0], "v1.0.0-4f7b5ef9"),  # generated humans (12 identities)
    ("policy_thesis", [V1_0], "v1.0.0-129af6f6"),  # v1.0.0-24f8bec4 while the pool hash read the wheel files' bytes
    ("thesis", [V1_0], "v1.0.0-bdd5aa1d"),  # v1.0.0-fb41b540 likewise
    ("smoke", [V1_0, 'scene.scenario="urban"'], "v1.0.0-f8b287ad"),  # procedural street props
    ("smoke", [V1_0, 'scene.scenario="over_the_shoulder"'], "v1.0.0-973cff1c"),
    ("policy", [V1_0], "v1.0.0-bc1e4466"),  # the 1.0 policy version of docs/results.md's trials
    ("policy", [V1_0, "camera.cull=true", "face.roi_scale=1.5", "face.fast_png=true"], "v1.0.0-d9acb626"),  # issue 31's speed settings
]
THESIS_CONFIGS = {"policy_thesis", "thesis"}


@pytest.mark.parametrize("name,overrides,version_id", [
    pytest.param(n, o, v, marks=[needs_thesis_pack] if n in THESIS_CONFIGS else [], id=f"{n}-{v}")
    for n, o, v in PINNED])
def test_version_ids_are_unchanged(name, overrides, version_id):
    assert resolve_inputs(load_config(REPO / "configs" / f"{name}.toml", overrides)).version_id == version_id


def test_the_occluder_pool_holds_the_pinned_objects():
    """The pool the pins were made with, object by object: a drift names the objects whose meshes changed
    (issue 29: with numpy's AVX-512 kernels 5 pybullet meshes came out other, so pools are built with numpy at AVX2 at most)."""
    from pipelines.assets.pool import pool_hash

    pinned = json.loads((REPO / "tests" / "pool_objects.json").read_text())
    pool_dir = objects_dir(load_config(REPO / "configs" / "smoke.toml"))
    catalog = json.loads((pool_dir / "catalog.json").read_text())
    built = {o["object_id"]: o["sha256"] for o in catalog["objects"]}
    changed = sorted(k for k in pinned["objects"].keys() | built.keys() if pinned["objects"].get(k) != built.get(k))
    assert not changed, f"{len(changed)} pool objects differ from the pinned pool: {changed[:10]}"
    assert pool_hash(pool_dir) == pinned["pool_hash"]


def test_procedural_objects_keep_their_source_path_literal():
    import numpy as np

    from pipelines.assets.procedural_objects import build_procedural
    from pipelines.assets.urban import build_urban

    objects = build_procedural(np.random.default_rng(0)) + build_urban(np.random.default_rng([0, 3]), 4)
    assert objects and all(o.source_path.startswith("procedural_objects.") for o in objects)


@pytest.mark.parametrize("section,key", list(ADDED_LATER))
def test_a_key_added_after_1_0_left_at_its_1_0_value_is_not_in_the_recipe_and_changed_is_a_new_version(section, key):
    from pipelines.resolved import resolve_scenario

    config = load_config(REPO / "configs" / "smoke.toml", [V1_0, f"{section}.{key}={_toml(ADDED_LATER[section, key])}"])
    assert key not in config.recipe(resolve_scenario(config))[section]
    other = {False: "true", "passes": '"depth"', "all": '"geometry"'}[ADDED_LATER[section, key]]
    assert resolve_inputs(load_config(REPO / "configs" / "smoke.toml", [V1_0, f"{section}.{key}={other}"])).version_id != "v1.0.0-4f7b5ef9"


def _toml(value) -> str:
    return "true" if value is True else "false" if value is False else f'"{value}"' if isinstance(value, str) else str(value)


def test_the_data_version_selects_the_settings_a_config_leaves_out():
    """1.1 is the default and the shipped configs' version; a 1.0 config gets 1.0's settings; a key set in the file wins."""
    for name in ("default", "smoke", "policy", "thesis", "policy_thesis"):
        assert load_config(REPO / "configs" / f"{name}.toml").dataset.version == "1.1.0"
    for series, settings in SETTINGS.items():
        config = load_config(None, [f'dataset.version="{series}.0"'])
        assert {(s, k): getattr(getattr(config, s), k) for s, k in settings} == settings
    assert load_config(None).face.occlusion == "depth" and load_config(None, [V1_0]).face.occlusion == "passes"
    assert load_config(None, [V1_0, "camera.cull=true"]).camera.cull is True
    assert load_config(None, ['dataset.version="1.0.7"']).camera.cull is False  # patch releases share their series' settings
    assert load_config(None, ['dataset.version="2.0.0"']).camera.cull is True  # later versions: the newest settings
