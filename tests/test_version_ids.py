"""Dataset version ids stay what they were: the restructuring of issue 13 changed no data contract.

A version id hashes the config recipe (scenario pack included), the human pack, the occluder
pool's catalog content (less the wheel files' own hashes; its entries carry each object's `source_path`, e.g. the literal
"procedural_objects.<builder>" of procedural shapes), the face models and CODEBASE_VERSION.
An id change means existing datasets no longer resolve: bump it on purpose or not at all.
"""

import pytest

from pipelines.config import load_config
from pipelines.dataset import resolve_inputs
from tests.conftest import REPO

PINNED = [  # (config, overrides, version id); the thesis-pack configs keep their recipes from before generated humans
    ("smoke", [], "v1.0.0-4f7b5ef9"),  # generated humans (12 identities)
    ("policy_thesis", [], "v1.0.0-129af6f6"),  # v1.0.0-24f8bec4 while the pool hash read the wheel files' bytes
    ("thesis", [], "v1.0.0-bdd5aa1d"),  # v1.0.0-fb41b540 likewise
    ("smoke", ['scene.scenario="urban"'], "v1.0.0-f8b287ad"),  # procedural street props
    ("smoke", ['scene.scenario="over_the_shoulder"'], "v1.0.0-973cff1c"),
]


@pytest.mark.parametrize("name,overrides,version_id", PINNED, ids=[f"{n}{'+' if o else ''}{o[0] if o else ''}" for n, o, _ in PINNED])
def test_version_ids_are_unchanged(name, overrides, version_id):
    assert resolve_inputs(load_config(REPO / "configs" / f"{name}.toml", overrides)).version_id == version_id


def test_procedural_objects_keep_their_source_path_literal():
    import numpy as np

    from pipelines.assets.procedural_objects import build_procedural
    from pipelines.assets.urban import build_urban

    objects = build_procedural(np.random.default_rng(0)) + build_urban(np.random.default_rng([0, 3]), 4)
    assert objects and all(o.source_path.startswith("procedural_objects.") for o in objects)
