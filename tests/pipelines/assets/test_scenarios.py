import numpy as np
import pytest

from pipelines.assets.scenarios import ScenarioError, load_scenario, make_scenario, registered
from pipelines.assets.urban import build_urban


@pytest.mark.parametrize("name", sorted(registered()))
def test_every_registered_pack_loads_with_valid_ranges(name):
    assert name in registered()
    pack = load_scenario(name)
    assert pack.name == name and pack.occluders >= 1
    assert 0 <= pack.occlusion_range[0] <= pack.occlusion_range[1] <= 1


def test_styles_match_the_scenarios():
    assert (load_scenario("indoor").source, load_scenario("indoor").style) == ("pool", "tumble")
    assert (load_scenario("urban").source, load_scenario("urban").style) == ("urban", "upright")
    assert (load_scenario("over_the_shoulder").source, load_scenario("over_the_shoulder").style) == ("humans", "person")


def test_user_pack_from_a_file(tmp_path):
    path = tmp_path / "alley.toml"
    path.write_text('name = "alley"\nsource = "urban"\nstyle = "upright"\nprops = 10\ndistance_range = [0.6, 1.0]\n')
    pack = load_scenario(str(path))
    assert pack.name == "alley" and pack.distance_range == (0.6, 1.0) and pack.props == 10


@pytest.mark.parametrize("data,needle", [
    ({"name": "x", "source": "moon", "style": "tumble"}, "source = 'moon'"),
    ({"name": "x", "source": "pool", "style": "fly"}, "style = 'fly'"),
    ({"name": "x", "source": "pool", "style": "tumble", "colour": 1}, "unknown key 'colour'"),
    ({"name": "x", "source": "pool", "style": "tumble", "occlusion_range": [0.9, 0.1]}, "occlusion_range"),
    ({"name": "x", "source": "pool"}, "missing key 'style'"),
])
def test_invalid_packs_name_the_problem(data, needle):
    with pytest.raises(ScenarioError, match=needle.replace("(", r"\(")):
        make_scenario(data, "pack.toml")


def test_unknown_name_lists_the_packs():
    with pytest.raises(ScenarioError, match="indoor"):
        load_scenario("moon")


def test_street_props_stand_upright_sized_like_street_furniture():
    props = build_urban(np.random.default_rng(0), 20)
    again = build_urban(np.random.default_rng(0), 20)
    assert [(p.object_id, p.size_m) for p in props] == [(p.object_id, p.size_m) for p in again]  # deterministic
    kinds = {p.kind for p in props}
    assert kinds <= {"pole", "traffic_sign", "traffic_light", "tree", "bin"} and len(kinds) >= 3
    for prop in props:
        verts = np.concatenate([part.vert for part in prop.parts])
        height = np.ptp(verts[:, 2])
        assert 1.6 <= height <= 4.6, prop.object_id  # tall enough to reach a face at ~1.6 m
