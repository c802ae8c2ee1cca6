"""Dataset version ids stay what they were: the restructuring of issue 13 changed no data contract.

A version id hashes the config recipe (scenario pack included), the human pack, the occluder
pool's catalog content (less the wheel files' own hashes; its entries carry each object's `source_path`, e.g. the literal
"procedural_objects.<builder>" of procedural shapes), the face models and CODEBASE_VERSION.
An id change means existing datasets no longer resolve: bump it on purpose or not at all.
The thesis-pack rows need the thesis pack; where it is absent they skip and say how to get it.
"""

import json

import pytest

from pipelines.config import OPT_IN, load_config
from pipelines.dataset import resolve_inputs
from tests.conftest import REPO, needs_thesis_pack

PINNED = [  # (config, overrides, version id); the thesis-pack configs keep their recipes from before generated humans
    ("smoke", [], "v1.0.0-4f7b5ef9"),  # generated humans (12 identities)
    ("policy_thesis", [], "v1.0.0-129af6f6"),  # v1.0.0-24f8bec4 while the pool hash read the wheel files' bytes
    ("thesis", [], "v1.0.0-bdd5aa1d"),  # v1.0.0-fb41b540 likewise
    ("smoke", ['scene.scenario="urban"'], "v1.0.0-f8b287ad"),  # procedural street props
    ("smoke", ['scene.scenario="over_the_shoulder"'], "v1.0.0-973cff1c"),
]
THESIS_CONFIGS = {"policy_thesis", "thesis"}


@pytest.mark.parametrize("name,overrides,version_id", [
    pytest.param(n, o, v, marks=[needs_thesis_pack] if n in THESIS_CONFIGS else [], id=f"{n}{'+' if o else ''}{o[0] if o else ''}")
    for n, o, v in PINNED])
def test_version_ids_are_unchanged(name, overrides, version_id):
    assert resolve_inputs(load_config(REPO / "configs" / f"{name}.toml", overrides)).version_id == version_id


def test_the_occluder_pool_holds_the_pinned_objects():
    """The pool the pins were made with, object by object: a drift names the objects whose meshes changed
    (issue 29: with numpy's AVX-512 kernels 5 pybullet meshes came out other, so pools are built with numpy at AVX2 at most)."""
    from pipelines.assets.pool import pool_hash

    pinned = json.loads((REPO / "tests" / "pool_objects.json").read_text())
    objects_dir = load_config(REPO / "configs" / "smoke.toml").objects_dir()
    catalog = json.loads((objects_dir / "catalog.json").read_text())
    built = {o["object_id"]: o["sha256"] for o in catalog["objects"]}
    changed = sorted(k for k in pinned["objects"].keys() | built.keys() if pinned["objects"].get(k) != built.get(k))
    assert not changed, f"{len(changed)} pool objects differ from the pinned pool: {changed[:10]}"
    assert pool_hash(objects_dir) == pinned["pool_hash"]


def test_procedural_objects_keep_their_source_path_literal():
    import numpy as np

    from pipelines.assets.procedural_objects import build_procedural
    from pipelines.assets.urban import build_urban

    objects = build_procedural(np.random.default_rng(0)) + build_urban(np.random.default_rng([0, 3]), 4)
    assert objects and all(o.source_path.startswith("procedural_objects.") for o in objects)


@pytest.mark.parametrize("section,key", OPT_IN)
def test_an_opt_in_option_left_off_is_not_in_the_recipe_and_switched_on_is_a_new_version(section, key):
    from pipelines.resolved import resolve_scenario

    config = load_config(REPO / "configs" / "smoke.toml")
    assert key not in config.recipe(resolve_scenario(config))[section]
    assert resolve_inputs(load_config(REPO / "configs" / "smoke.toml", [f"{section}.{key}=true"])).version_id != "v1.0.0-4f7b5ef9"
