import pytest

from pipelines.assets.splits import SplitError, split_assets
from pipelines.config import SplitSection

IDENTITY = {h: h for h in range(1, 36)} | {8: 7, 12: 11, 35: 34}
OBJECTS = [f"obj-{i:02d}" for i in range(62)]


def test_pools_are_disjoint_and_sized_like_the_thesis():
    pools = split_assets(IDENTITY, OBJECTS, SplitSection(), seed=0)
    assert not set(pools.humans["train"]) & set(pools.humans["val"])
    assert not set(pools.objects["train"]) & set(pools.objects["val"])
    assert len(pools.objects["val"]) == 13 and len(pools.objects["train"]) == 49
    assert 7 <= len(pools.humans["val"]) <= 8
    assert pools.check() == {"humans_disjoint": True, "identities_disjoint": True, "objects_disjoint": True}


@pytest.mark.parametrize("seed", range(6))
def test_near_duplicates_stay_in_one_split(seed):
    pools = split_assets(IDENTITY, OBJECTS, SplitSection(), seed=seed)
    for a, b in ((7, 8), (11, 12), (34, 35)):
        assert (a in pools.humans["val"]) == (b in pools.humans["val"])


def test_split_is_deterministic_per_seed():
    a = split_assets(IDENTITY, OBJECTS, SplitSection(), seed=3)
    assert a == split_assets(IDENTITY, OBJECTS, SplitSection(), seed=3)
    assert a.humans != split_assets(IDENTITY, OBJECTS, SplitSection(), seed=4).humans


def test_test_scenes_draw_from_held_out_assets():
    pools = split_assets(IDENTITY, OBJECTS, SplitSection(), seed=0)
    assert pools.for_split("test") == pools.for_split("val")


def test_impossible_split_is_explained():
    with pytest.raises(SplitError, match="val_objects=62"):
        split_assets(IDENTITY, OBJECTS, SplitSection(val_objects=62), seed=0)
