import pytest

from pipelines.config import load_config
from pipelines.face.observe import crop_box
from pipelines.sweep import plan_scenes, scene_seed


def test_crop_box_has_the_crop_aspect_and_contains_the_grown_box():
    x0, y0, x1, y1 = crop_box((100, 100, 200, 200), margin=0.25, height=160, width=128)
    assert (y1 - y0) / (x1 - x0) == pytest.approx(160 / 128)
    assert x1 - x0 == pytest.approx(150) and (x0 + x1) / 2 == pytest.approx(150)
    tall = crop_box((0, 0, 50, 200), margin=0.0, height=160, width=128)
    assert tall[3] - tall[1] == pytest.approx(200) and (tall[3] - tall[1]) / (tall[2] - tall[0]) == pytest.approx(1.25)


def test_scene_seeds_are_deterministic_distinct_and_int64():
    seeds = [scene_seed(0, i) for i in range(200)]
    assert seeds == [scene_seed(0, i) for i in range(200)]
    assert len(set(seeds)) == 200 and all(0 <= s < 2**63 for s in seeds)
    assert scene_seed(1, 0) != scene_seed(0, 0)


def test_plans_cover_every_split_in_order():
    config = load_config(None, ["splits.train_scenes=3", "splits.val_scenes=2", "splits.test_scenes=1"])
    plans = plan_scenes(config)
    assert [p.split for p in plans] == ["train"] * 3 + ["val"] * 2 + ["test"]
    assert [p.scene_id for p in plans] == list(range(6))
