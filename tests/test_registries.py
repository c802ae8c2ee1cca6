"""Invariants of every registered entry: engines, face backends, backbones, policies, label rules,
scenario packs. Each test is parametrised over its registry, so a new entry is tested without
editing a test (in the manner of dm_control's suite tests)."""

from __future__ import annotations

import numpy as np
import pytest

from core.engines import ENGINES
from core.registry import Registry, UnknownName
from datacards.cli import SUBCOMMANDS
from labelers.engine import GRID_RULES
from labelers.rules import RULES, SOFT_RULES, smooth
from labelers.spec import builtin_specs
from pipelines.assets.scenarios import OBJECT_SOURCES, load_scenario, registered
from pipelines.face.backends import BACKENDS, get_backend
from pipelines.resolved import objects_dir
from tests.conftest import SMOKE
from training.live.policies import POLICIES, make_policy
from training.net.backbones import BACKBONES
from training.offline.engine import REPLAY_POLICIES, TAKES_ARGUMENT, replay
from training.policies.moves import Context

REGISTRIES = {"engine": ENGINES, "face backend": BACKENDS, "backbone": BACKBONES, "policy": POLICIES, "label rule": RULES,
              "replay policy": REPLAY_POLICIES, "object source": OBJECT_SOURCES, "card subcommand": SUBCOMMANDS}


@pytest.mark.parametrize("kind", sorted(REGISTRIES))
def test_every_registry_refuses_an_unknown_name_listing_what_it_holds(kind):
    registry = REGISTRIES[kind]
    assert isinstance(registry, Registry) and len(registry) >= 1
    with pytest.raises(UnknownName, match=f"unknown {kind} 'nope'.*{sorted(registry)[0]}"):
        registry["nope"]


# ---- engines

_OFFSET = 0


def _init(offset: int) -> None:
    global _OFFSET
    _OFFSET = offset


def _work(item: int) -> tuple[int, int]:
    return item, item * item + _OFFSET


@pytest.mark.slow
@pytest.mark.parametrize("name", list(ENGINES))
def test_every_engine_runs_init_once_per_worker_and_keeps_the_input_order(name):
    results = list(ENGINES[name](_init, (7,), _work, range(6), 2, ordered=True))
    assert results == [(i, i * i + 7) for i in range(6)]


# ---- face backends

@pytest.mark.parametrize("name", list(BACKENDS))
def test_every_face_backend_detects_and_embeds_a_rendered_face_the_same_way_twice(name):
    from pipelines.config import load_config
    from pipelines.face.observe import Observer
    from pipelines.resolved import resolve_humans
    from pipelines.sim.grid import camera_position
    from pipelines.sim.render import Renderer
    from pipelines.sim.scene import build_scene

    config = load_config(SMOKE)
    pack = resolve_humans(config)
    human = pack.load(pack.ids[0])
    renderer = Renderer(config.camera.width, config.camera.height)
    try:
        backend = get_backend(name)
        observer = Observer(renderer, backend, config.camera, config.face)
        scene = build_scene(human, [], config.camera)
        renderer.bind(scene)
        scene.set_camera(camera_position(human.face_center, config.grid.distance, 0.0, 0.0))
        first, second = observer.look(scene, human), observer.look(scene, human)
    finally:
        renderer.close()
    assert first.detection is not None and first.embedding is not None
    assert first.embedding.ndim == 1 and np.isfinite(first.embedding).all()
    np.testing.assert_allclose(first.embedding, second.embedding, atol=1e-6)
    assert backend.describe()["name"] == name


# ---- backbones

@pytest.mark.parametrize("name", list(BACKBONES))
def test_every_backbone_builds_offline_and_feeds_both_heads_and_the_depth_decoder(name):
    import torch

    from training.net.model import HydraNet, ModelArgs

    model = HydraNet(ModelArgs(backbone=name, depth=True)).eval()
    with torch.no_grad():
        out = model(torch.zeros(2, 3, 64, 64))
    assert out["h"].shape == (2, 3) and out["v"].shape == (2, 3)
    assert out["depth"].shape == (2, 1, 64, 64)


# ---- policies

@pytest.fixture(scope="module")
def policy_kwargs(tmp_path_factory):
    """Arguments per policy: `model` needs a checkpoint (an untrained small HydraNet is enough here)."""
    import torch

    from training.net.model import HydraNet, ModelArgs

    args = ModelArgs(backbone="mobilenet_v3_small", depth=False)
    path = tmp_path_factory.mktemp("policy") / "best.pt"
    torch.save({"model": HydraNet(args).state_dict(), "model_args": args.to_dict(), "label_column": "ec",
                "config": {"input_size": [80, 64], "data": None}, "dataset_version": "v0"}, path)
    return {"model": {"checkpoint": str(path)}}


def _crops(seed: int) -> tuple[bytes, bytes]:
    from schemas.samples import encode_depth, encode_face

    rng = np.random.default_rng(seed)
    face = rng.integers(0, 256, (160, 128, 3), dtype=np.uint8)
    depth = np.full((160, 128), 2000, np.uint16)
    depth[:, :40] = 1200  # a near occluder on the left
    return encode_face(face, 90), encode_depth(depth)


@pytest.mark.parametrize("name", list(POLICIES))
def test_every_policy_moves_at_most_one_step_per_axis_the_same_way_for_the_same_seed(name, policy_kwargs):
    policy = make_policy(name, **policy_kwargs.get(name, {}))
    for crops in (_crops(0), None):  # a detected view and a lost face
        moves = []
        for _ in range(2):
            ctx = Context(crops, (1, 0), np.random.default_rng(3), look=lambda dh, dv: 0.5 + 0.1 * dh - 0.05 * dv)
            moves.append(tuple(policy.decide(ctx)))
        assert moves[0] == moves[1]
        assert all(isinstance(m, int) and m in (-1, 0, 1) for m in moves[0])


# ---- label rules

def _spec_of(rule: str):
    return next(s for s in builtin_specs().values() if s.rule == rule)


@pytest.mark.parametrize("rule", list(RULES))
def test_every_label_rule_gives_class_probabilities_and_no_side_on_a_flat_series(rule):
    spec = _spec_of(rule)
    rng = np.random.default_rng(0)
    series = rng.uniform(0, 1, (40, 20))
    labels = RULES[rule](smooth(series, spec.smoothing), spec)
    assert labels.shape == (40, 20, 3)
    known = np.isfinite(labels).all(axis=-1)
    assert known.any() and (labels[known] >= 0).all()
    np.testing.assert_allclose(labels[known].sum(axis=-1), 1.0)
    np.testing.assert_array_equal(RULES[rule](smooth(series[:1], spec.smoothing), spec), labels[:1])  # rows are independent
    reach = max(spec.border, spec.window or 0)  # where the whole window fits (ec corrects cut windows, docs/method.md §3)
    flat = RULES[rule](smooth(np.full((1, 20), 0.5), spec.smoothing), spec)[0, reach:20 - reach]
    np.testing.assert_allclose(flat[:, 0], flat[:, 2])
    if rule not in SOFT_RULES:
        assert (flat[:, 1] == 1).all()


@pytest.mark.parametrize("rule", list(RULES))
def test_every_label_rule_points_up_a_rising_series_and_down_a_falling_one(rule):
    spec = _spec_of(rule)
    rising = np.linspace(0, 1, 20)[None]
    interior = slice(spec.border, 20 - spec.border)
    up = RULES[rule](smooth(rising, spec.smoothing), spec)[0, interior]
    down = RULES[rule](smooth(rising[:, ::-1].copy(), spec.smoothing), spec)[0, interior]
    assert (up[:, 2] > up[:, 0]).all() and (down[:, 0] > down[:, 2]).all()


def test_the_soft_rules_are_registered_rules():
    assert set(SOFT_RULES) <= set(RULES)


# ---- scenario packs

@pytest.mark.parametrize("name", sorted(registered()))
def test_every_scenario_pack_validates_in_a_config_and_hashes_stably(name):
    from pipelines.config import load_config
    from pipelines.resolved import resolve

    pack = load_scenario(name)
    assert pack.name == name and pack.hash == load_scenario(name).hash
    config = load_config(SMOKE, [f'scene.scenario="{name}"'])
    assert resolve(config).recipe()["scene"]["pack"] == pack.to_dict()


def test_a_model_trained_on_lost_faces_decides_on_the_projected_crop_and_undoes_without_one(policy_kwargs):
    from training.policies.crop import ModelPolicy

    checkpoint = policy_kwargs["model"]["checkpoint"]
    acting, undoing = ModelPolicy(checkpoint, acts_when_lost=True), ModelPolicy(checkpoint)
    look = lambda dh, dv: 0.0  # noqa: E731
    crops = _crops(1)
    seen = Context(crops, (1, 0), np.random.default_rng(0), look)
    lost = Context(None, (1, 0), np.random.default_rng(0), look, projected=crops)
    assert acting.decide(lost) == acting.decide(seen)
    assert undoing.decide(lost) == (-1, 0)
    assert acting.decide(Context(None, (1, 0), np.random.default_rng(0), look)) == (-1, 0)  # face off the frame: undo


@pytest.mark.parametrize("name", list(REPLAY_POLICIES))
def test_every_replay_policy_walks_the_recorded_grids_one_cell_per_axis(name, smoke_labelled, policy_kwargs):
    """Each replay policy builds on a real version and its walks stay on the grid, moving at most one cell per step."""
    from schemas.info import open_version

    version = open_version(smoke_labelled)
    policy = f"{name}:ec" if name in TAKES_ARGUMENT else name
    summary, table, _ = replay(version, [policy], steps=3, checkpoint=policy_kwargs["model"]["checkpoint"], progress=False)
    assert policy in summary["interior"]["all"]
    rows = [row for row in table.to_pylist() if row["policy"] == policy]
    assert rows
    by_walk: dict = {}
    for row in rows:
        by_walk.setdefault((row["start_set"], row["walk"]), []).append(row)
    cols, rows_n = version.info.grid.cols, version.info.grid.rows
    for steps in by_walk.values():
        steps.sort(key=lambda r: r["step"])
        for before, after in zip(steps, steps[1:]):
            assert abs(after["gx"] - before["gx"]) <= 1 and abs(after["gy"] - before["gy"]) <= 1
            assert 0 <= after["gx"] < cols and 0 <= after["gy"] < rows_n


@pytest.mark.parametrize("rule", list(GRID_RULES))
def test_every_rule_a_spec_may_name_labels_whole_grids_with_class_probabilities(rule):
    """Each rule of a label spec (RULE_PARAMS) is a grid rule, and each grid rule is one a spec may name."""
    from labelers.spec import RULE_PARAMS

    assert set(GRID_RULES) == set(RULE_PARAMS)
    spec = _spec_of(rule)
    scores = np.random.default_rng(1).uniform(0, 1, (2, 9, 8))
    horizontal, vertical = GRID_RULES[rule](scores, spec, {})
    assert horizontal.shape == vertical.shape == (2, 9, 8, 3)
    for labels in (horizontal, vertical):
        known = np.isfinite(labels).all(axis=-1)
        assert known.any()
        np.testing.assert_allclose(labels[known].sum(axis=-1), 1.0)


# ---- object sources

@pytest.mark.parametrize("name", list(OBJECT_SOURCES))
def test_every_object_source_is_one_a_scenario_pack_uses_and_gives_occluders_or_people(name):
    from pipelines.assets.scenarios import load_scenario, registered, scenario_objects
    from pipelines.config import load_config

    packs = [load_scenario(n) for n in sorted(registered())]
    pack = next((p for p in packs if p.source == name), None)
    assert pack is not None, f"no registered scenario pack uses object source {name!r}"
    config = load_config("configs/smoke.toml")
    objects = scenario_objects(pack, objects_dir(config), config.dataset.seed)
    source = OBJECT_SOURCES[name]
    assert bool(objects) != source.other_people  # objects to draw from, or other people of the split instead
    assert all(o.object_id == key for key, o in objects.items())
