import pytest

from pipelines.config import ConfigError, SweepConfig, load_config
from pipelines.resolved import gallery_settings, humans_dir, machine_cache_dir, objects_dir, resolve_scenario
from tests.conftest import REPO


def test_defaults_follow_the_thesis():
    c = SweepConfig()
    assert (c.grid.cols, c.grid.rows, c.grid.spacing, c.grid.distance, c.grid.aim) == (20, 20, 0.02, 2.0, "straight")
    assert (c.face.crop_height, c.face.crop_width) == (160, 128)


@pytest.mark.parametrize("name", ["default", "smoke", "thesis"])
def test_shipped_configs_load(name):
    config = load_config(REPO / "configs" / f"{name}.toml")
    assert config.dataset.name == name


def test_thesis_config_is_full_scale():
    c = load_config(REPO / "configs" / "thesis.toml")
    assert (c.splits.train_scenes, c.splits.val_scenes) == (1500, 200)


def test_overrides_win_over_file_values():
    c = load_config(REPO / "configs" / "smoke.toml", ["grid.cols=4", "engine.workers=1", "scene.scenario=urban"])
    assert c.grid.cols == 4 and c.engine.workers == 1 and resolve_scenario(c).style == "upright"


@pytest.mark.parametrize(
    "override,needle",
    [
        ("grid.cols=-3", "'grid.cols'"),
        ("grid.spacing=0", "'grid.spacing'"),
        ("grid.aim=\"sideways\"", "['straight', 'face']"),
        ("grid.colls=4", "valid keys here"),
        ("splits.holdout_scenes=3", "'splits.holdout_scenes'"),
        ("grid.cols=\"six\"", "not a valid int"),
        ("engine.kind=\"slurm\"", "['local', 'ray']"),
    ],
)
def test_bad_values_name_the_key(override, needle):
    with pytest.raises(ConfigError) as info:
        load_config(None, [override])
    assert needle in str(info.value)


def test_a_bad_scenario_is_named_where_the_config_is_resolved_and_a_stored_config_reads_no_file(tmp_path):
    from pipelines.config import config_from_dict

    config = load_config(None, ['scene.scenario="moon"'])  # reading the config reads nothing it names
    with pytest.raises(ConfigError, match="config key 'scene.scenario': unknown scenario 'moon'"):
        resolve_scenario(config)
    gone = str(tmp_path / "gone.toml")
    assert config_from_dict(load_config(None, [f'scene.scenario="{gone}"']).to_dict()).scene.scenario == gone
    with pytest.raises(ConfigError, match="not found"):
        resolve_scenario(load_config(None, [f'scene.scenario="{gone}"']))
    near = tmp_path / "near.toml"
    near.write_text('name = "near"\nsource = "pool"\nstyle = "tumble"\ndistance_range = [0.4, 2.5]\n')
    with pytest.raises(ConfigError, match=r"distance_range \[0.4, 2.5\] must stay below grid.distance 2.0"):
        resolve_scenario(load_config(None, [f'scene.scenario="{near}"']))


def test_missing_and_malformed_files(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load_config(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[grid\ncols = 3")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(bad)


def test_recipe_ignores_paths_and_workers():
    a = load_config(None, ["engine.workers=1", "output.root=\"/tmp/a\""])
    b = load_config(None, ["engine.workers=2", "output.root=\"/tmp/b\""])
    scenario = resolve_scenario(a)
    assert a.recipe(scenario) == b.recipe(scenario)
    assert a.recipe(scenario) != load_config(None, ["grid.cols=5"]).recipe(scenario)


def test_humans_and_galleries_are_kept_per_machine_and_the_pool_per_checkout(tmp_path, monkeypatch):
    """Generated humans and gallery embeddings are named by what they are made from, so a fresh clone reuses
    them from ~/.cache/activeface (issue 30: ~25 s of a fresh clone's make dataset); one folder when asked."""
    from pipelines.config import CACHE_ENV

    monkeypatch.delenv(CACHE_ENV, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    config = load_config(None)
    assert machine_cache_dir(config) == tmp_path / "xdg" / "activeface"
    assert gallery_settings(config).cache_dir == tmp_path / "xdg" / "activeface"
    assert humans_dir(config).parent == tmp_path / "xdg" / "activeface" / "humans"
    assert objects_dir(config) == REPO / ".cache" / "objects"
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "one"))
    assert machine_cache_dir(load_config(None)) == objects_dir(load_config(None)).parent == tmp_path / "one"
    monkeypatch.delenv(CACHE_ENV)
    assert machine_cache_dir(load_config(None, [f'assets.cache="{tmp_path / "mine"}"'])) == tmp_path / "mine"
