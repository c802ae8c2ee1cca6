import math

import numpy as np
import pytest

from pipelines.assets.humans import HumanPack
from pipelines.config import load_config
from pipelines.face import gallery as gallery_module
from pipelines.face.gallery import Gallery, build_gallery, identity_groups
from pipelines.resolved import gallery_settings, humans_dir


def toy_gallery():
    rng = np.random.default_rng(0)
    centres = {1: rng.normal(size=8), 2: rng.normal(size=8), 3: rng.normal(size=8)}
    ids, vectors = [], []
    for human, centre in centres.items():
        for _ in range(5):
            ids.append(human)
            vectors.append(centre + 0.01 * rng.normal(size=8))
    return Gallery(np.array(ids, np.int16), np.array(vectors, np.float32), {1: 1, 2: 2, 3: 2}), centres


def test_match_uses_the_nearest_embedding_and_the_thesis_score():
    gallery, centres = toy_gallery()
    match = gallery.match(centres[1].astype(np.float32), true_human=1)
    assert match.nearest_id == 1 and match.correct
    assert match.score == pytest.approx(math.exp(-match.distance))
    assert match.true_distance == pytest.approx(match.distance)


def test_a_match_inside_the_identity_group_is_correct_and_a_wrong_one_is_scored_anyway():
    gallery, centres = toy_gallery()
    inside = gallery.match(centres[3].astype(np.float32), true_human=2)
    assert inside.nearest_id == 3 and inside.correct  # 2 and 3 are one identity
    wrong = gallery.match(centres[1].astype(np.float32), true_human=3)
    assert not wrong.correct and wrong.true_distance > wrong.distance
    assert wrong.score > wrong.true_score  # the score is the nearest identity's, right or wrong


def test_identity_groups_from_distance_and_from_known_pairs():
    ids = np.repeat(np.arange(1, 5), 5).astype(np.int16)
    base = np.eye(4, 8)[np.repeat(np.arange(4), 5)].astype(np.float32)
    base[5:10] = base[0:5] + 0.01  # human 2 nearly equals human 1
    groups = identity_groups(ids, base, threshold=0.1, known=((3, 4),))
    assert groups == {1: 1, 2: 1, 3: 3, 4: 3}
    assert identity_groups(ids, base, threshold=0.0) == {1: 1, 2: 2, 3: 3, 4: 4}


class FakeBackend:
    def describe(self):
        return {"name": "fake"}


class FakeObserver:
    backend = FakeBackend()


def test_gallery_cache_is_used_and_keyed_by_content(tmp_path, monkeypatch, converted_pack):
    config = load_config(None, [f'assets.cache="{tmp_path}"', ("assets.humans", str(converted_pack))])
    pack = HumanPack(humans_dir(config))
    observer = FakeObserver()
    calls = []

    def fake_render(pack, human_id, observer, config):
        calls.append(human_id)
        return np.full((5, 4), human_id, np.float32)

    monkeypatch.setattr(gallery_module, "render_views", fake_render)
    first = build_gallery(pack, observer, gallery_settings(config))
    assert sorted(calls) == pack.ids and first.embeddings.shape == (5 * len(pack.ids), 4)
    calls.clear()
    second = build_gallery(pack, observer, gallery_settings(config))
    assert calls == [] and np.array_equal(first.embeddings, second.embeddings)
    other = load_config(None, [f'assets.cache="{tmp_path}"', "gallery.elevation=10"])
    build_gallery(pack, observer, gallery_settings(other))
    assert sorted(calls) == pack.ids  # a different rig is a different cache entry


def test_gallery_embeds_on_the_same_threads_whatever_the_process_has(tmp_path, monkeypatch, converted_pack):
    """A descriptor's last bits follow torch's thread count: the gallery (embedded in the parent process) used
    the machine's core count, so its bits, and every score, depended on the machine. It now embeds on
    GALLERY_THREADS threads, and the process keeps its own setting."""
    import torch

    from pipelines.face.backends import GALLERY_THREADS

    config = load_config(None, [f'assets.cache="{tmp_path}"', ("assets.humans", str(converted_pack))])
    pack = HumanPack(humans_dir(config))
    seen = []

    def fake_render(pack, human_id, observer, config):
        seen.append(torch.get_num_threads())
        return np.full((5, 4), human_id, np.float32)

    monkeypatch.setattr(gallery_module, "render_views", fake_render)
    before = torch.get_num_threads()
    try:
        torch.set_num_threads(1 if GALLERY_THREADS != 1 else 3)
        build_gallery(pack, FakeObserver(), gallery_settings(config))
        assert torch.get_num_threads() == (1 if GALLERY_THREADS != 1 else 3)
    finally:
        torch.set_num_threads(before)
    assert seen and set(seen) == {GALLERY_THREADS}


def test_the_gallery_cache_does_not_depend_on_culling(converted_pack):
    from pipelines.face.gallery import cache_key

    pack = HumanPack(humans_dir(load_config(None, [("assets.humans", str(converted_pack))])))
    keys = {cache_key(pack, pack.ids[0], gallery_settings(load_config(None, o)), {"name": "fake"}) for o in (["camera.cull=false"], ["camera.cull=true"])}
    assert len(keys) == 1  # the gallery never culls: switching culling on reuses the gallery


def test_a_gallery_rendered_on_two_worker_processes_is_the_one_rendered_here_bit_for_bit(tmp_path, converted_pack):
    from pipelines.face.gallery import render_gallery

    galleries = {}
    for workers in (1, 2):
        config = load_config(None, [f'assets.cache="{tmp_path / str(workers)}"', ("assets.humans", str(converted_pack))])
        settings = gallery_settings(config)
        galleries[workers] = render_gallery(HumanPack(humans_dir(config)), settings, workers=workers)
        assert len(list((settings.cache_dir / "gallery").glob("*.npy"))) == len(HumanPack(humans_dir(config)).ids)
    one, two = galleries[1], galleries[2]
    assert np.array_equal(one.human_ids, two.human_ids) and one.embeddings.tobytes() == two.embeddings.tobytes()
    assert one.identity == two.identity and one.skipped == two.skipped
