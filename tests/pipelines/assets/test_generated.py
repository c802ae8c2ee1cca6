"""Generated identities (anny): deterministic, cached by recipe, shaped like the pack, the default source."""

import dataclasses
import hashlib
import json

import numpy as np
import pytest

from pipelines.assets.generated import FACE_CHANGE_PREFIXES, PHENOTYPE_RANGES, GeneratedHumans, identity_parameters
from pipelines.config import load_config
from pipelines.resolved import gallery_settings, resolve, resolve_scenario
from pipelines.sections import HumanSection

# sha256 of the recipes of configs/policy.toml and configs/thesis.toml before generated humans existed:
# the thesis-pack configs keep them (tests/test_version_ids.py pins the ids).
OLD_RECIPES = {"configs/policy_thesis.toml": "e0f11bede82146d78018ab97ec21525d589a0e8fa57ceb32266cd5919cb712af",
               "configs/thesis.toml": "37b9770767d1496f96694ffe565678475c23315c200487ed22ba136841b6a7ff"}


def files_of(root, ids):
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for h in ids for p in sorted((root / f"human_{h:02d}").iterdir())} | {"topology.npz": hashlib.sha256((root / "topology.npz").read_bytes()).hexdigest()}


@pytest.fixture(scope="module")
def two_caches(tmp_path_factory):
    section = HumanSection(count=2, seed=5)
    a = GeneratedHumans(tmp_path_factory.mktemp("a"), section).ensure()
    b = GeneratedHumans(tmp_path_factory.mktemp("b"), section).ensure()
    return a, b


def test_the_same_seed_gives_the_same_bytes(two_caches):
    a, b = two_caches
    assert files_of(a.root, a.ids) == files_of(b.root, b.ids)
    assert a.pack_hash == b.pack_hash and a.root.name == b.root.name


def test_identities_differ_and_look_like_the_pack(two_caches):
    humans, _ = two_caches
    one, two = humans.load(1), humans.load(2)
    assert not np.allclose(one.parts[0].vert, two.parts[0].vert)
    for human in (one, two):
        assert abs(human.yaw_deg) < 5  # generated facing +x already
        assert 1.2 < human.face_center[2] < 1.9 and 0.1 < human.face_height < 0.2
        assert len(human.face_mask.face) > 100
        body = human.parts[0]
        assert body.texture.is_file() and body.uv.shape == (len(body.vert), 2)
        assert np.allclose(np.linalg.norm(body.normal, axis=1), 1, atol=1e-4)
    meta = humans.meta(1)
    assert meta["source"] == "anny" and meta["identity"]["phenotypes"].keys() == PHENOTYPE_RANGES.keys()
    assert len(meta["identity"]["face_changes"]) == 119
    assert all(label.startswith(FACE_CHANGE_PREFIXES) for label in meta["identity"]["face_changes"])


def test_the_recipe_names_the_cache_and_the_count_does_not(tmp_path):
    base = GeneratedHumans(tmp_path, HumanSection(count=4))
    assert GeneratedHumans(tmp_path, HumanSection(count=9)).root == base.root  # more identities reuse the first ones
    assert GeneratedHumans(tmp_path, HumanSection(count=9)).pack_hash != base.pack_hash
    for change in ({"seed": 1}, {"face_changes": 0.2}, {"texture_size": 256}):
        other = GeneratedHumans(tmp_path, dataclasses.replace(HumanSection(count=4), **change))
        assert other.root != base.root and other.pack_hash != base.pack_hash and other.human_hash(1) != base.human_hash(1)


def test_draws_follow_the_documented_distributions():
    labels = [f"nose-{k}" for k in range(119)]
    draws = [identity_parameters(HumanSection(), h, labels) for h in range(1, 301)]
    for name, (low, high) in PHENOTYPE_RANGES.items():
        values = np.array([d["phenotypes"][name] for d in draws])
        assert values.min() >= low and values.max() <= high and values.std() > (high - low) / 5
    changes = np.array([list(d["face_changes"].values()) for d in draws])
    assert abs(changes.std() - 0.35) < 0.02 and np.abs(changes).max() <= 1
    assert identity_parameters(HumanSection(), 7, labels) == identity_parameters(HumanSection(), 7, labels)
    assert identity_parameters(HumanSection(seed=1), 7, labels) != identity_parameters(HumanSection(), 7, labels)


def test_an_interrupted_identity_is_made_again(two_caches):
    humans, _ = two_caches
    before = files_of(humans.root, [2])
    (humans.root / "human_02" / "meta.json").unlink()  # meta.json is written last: without it the folder is unfinished
    (humans.root / ".human_02-leftover").mkdir()
    assert humans.missing() == [2]
    humans.ensure()
    assert files_of(humans.root, [2]) == before


def test_generated_humans_are_the_default_and_enter_the_recipe():
    config = load_config("configs/smoke.toml")
    assert config.generated_humans() and config.assets.humans == "anny"
    recipe = resolve(config).recipe()
    assert recipe["humans"] == dataclasses.asdict(config.humans) and "known_duplicates" not in recipe["splits"]
    assert gallery_settings(config).splits.known_duplicates == ()  # the pack's duplicates do not apply
    for path, digest in OLD_RECIPES.items():
        thesis = load_config(path, ['dataset.version="1.0.0"'])  # the configs sweep 1.1 now; their 1.0 recipes are unchanged
        assert not thesis.generated_humans()
        assert hashlib.sha256(json.dumps(thesis.recipe(resolve_scenario(thesis)), sort_keys=True).encode()).hexdigest() == digest
    assert load_config("configs/policy.toml").face.undetected_crops
    assert load_config("configs/policy.toml").splits.val_humans == 100


def test_making_identities_prints_none_of_warp_s_lines(tmp_path):
    """Warp (anny's skinning) greets, lists devices, times each kernel load and warns of a missing CUDA driver: none of it reaches a user."""
    import subprocess
    import sys

    code = ("from pipelines.assets.generated import GeneratedHumans\nfrom pipelines.sections import HumanSection\n"
            f"GeneratedHumans({str(tmp_path)!r}, HumanSection(count=2, seed=5)).ensure()\nprint('made')")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600,
                          env={**__import__("os").environ, "WARP_CACHE_PATH": str(tmp_path / "warp")})  # a cold kernel cache: its load is timed
    assert done.returncode == 0, done.stderr
    output = done.stdout + done.stderr
    assert done.stdout.strip().splitlines()[-1] == "made"
    assert "Warp" not in output and "CUDA" not in output and "Module" not in output, output
