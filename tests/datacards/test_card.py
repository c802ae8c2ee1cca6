"""Cards on the real smoke dataset: generation, rules, `datasets` loading, publishing."""

import json
import shutil

import pytest
import yaml

from datacards.card import CARD_FILE, split_front_matter, write_card
from datacards.cli import main
from datacards.publish import PublishError, export_version, push_preflight
from datacards.rules import check_card
from labelers.cli import main as labels_main
from schemas.info import open_version
from schemas.tables import SCORES

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def carded(smoke_run, tmp_path_factory):
    """A copy of the smoke version with labels (the four methods and a border-1 variant) and a card."""
    _, path = smoke_run
    copy = tmp_path_factory.mktemp("carded") / path.name
    shutil.copytree(path, copy)
    spec = copy.parent / "ds_b1.toml"
    spec.write_text('name = "ds_b1"\nrule = "derivative"\nthreshold = 0.02\nborder = 1\n')
    assert labels_main(["--data", str(copy), "--method", "all", "--spec", str(spec), "--no-figures"]) == 0
    assert main(["card", "--data", str(copy)]) == 0
    return copy


def test_card_front_matter_and_sections(carded):
    text = (carded / CARD_FILE).read_text()
    meta, body = split_front_matter(text)
    assert meta["license"] == "other" and meta["license_name"] == "open-mixed"  # generated humans: publishable
    assert "anny" in meta["license_details"] and "CC0" in meta["license_details"]
    assert {c["config_name"] for c in meta["configs"]} == {"scores", "scenes", "labels", "images"}
    scores_info = next(i for i in meta["dataset_info"] if i["config_name"] == "scores")
    assert [f["name"] for f in scores_info["features"]] == SCORES.names  # generated from schemas/
    for heading in ("## How it was made", "## Assets and licences", "## Schema", "## Statistics", "## Figures",
                    "## Limitations and biases", "## How to load it", "## Citation"):
        assert heading in body
    assert "pybullet==3.2.7" in body and "**Licence: open" in body and "generated identities (anny)" in body
    limits = body.split("## Limitations and biases")[1].split("## How to load it")[0]
    assert "12 generated anny identities" in limits and "Research-only" not in limits and "33 MakeHuman" not in limits
    assert "| render path | face window: 2.5 projected face heights wide" in body  # provenance of the render path
    assert "culled human" in body and "one pass against the colour depth" in body  # data version 1.1's settings
    assert "| scenario | indoor, pack `" in body and "| data version | 1.1.0" in body
    assert "figures/samples.png" in body and (carded / "figures" / "samples.png").is_file()
    assert check_card(open_version(carded)) == []


def test_card_is_regenerated_not_appended(carded):
    before = (carded / CARD_FILE).read_bytes()
    write_card(open_version(carded))
    assert (carded / CARD_FILE).read_bytes() == before


def test_broken_card_lists_each_problem(carded):
    version = open_version(carded)
    meta, body = split_front_matter((carded / CARD_FILE).read_text())
    meta.pop("pretty_name")
    meta["configs"][0]["data_files"][0]["path"] = "scores/nothing-*.parquet"
    scores_info = next(i for i in meta["dataset_info"] if i["config_name"] == "scores")
    next(f for f in scores_info["features"] if f["name"] == "score")["dtype"] = "float64"
    meta["dataset_info"] = [i for i in meta["dataset_info"] if i["config_name"] != "labels"]
    broken = "---\n" + yaml.safe_dump(meta, sort_keys=False) + "---\n" + body
    problems = check_card(version, broken)
    assert "missing required key 'pretty_name'" in problems
    assert any("'scores/nothing-*.parquet'" in p and "matches no file" in p for p in problems)
    assert any("config 'scores': features differ" in p and "'score'" in p for p in problems)
    assert any("config 'labels': no dataset_info" in p for p in problems)
    assert check_card(version, "no front matter") == [f"{carded / CARD_FILE}: front matter unreadable: {carded / CARD_FILE}: no YAML front matter (the card must start with '---')"]


def test_every_config_loads_offline_with_datasets(carded, tmp_path, monkeypatch):
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    monkeypatch.setenv("HF_DATASETS_OFFLINE", "1")
    import datasets

    info = open_version(carded).info
    sizes = {}
    for config in ("scores", "scenes", "labels", "images"):
        loaded = datasets.load_dataset(str(carded), config, cache_dir=str(tmp_path / "hf"))
        sizes[config] = {split: ds.num_rows for split, ds in loaded.items()}
    assert sizes["scores"] == {"train": 2 * 64, "validation": 64}
    assert sizes["scenes"] == {"full": 3}
    assert sum(sizes["images"].values()) == info.counts.detected
    image = loaded["train"][0]["face"]
    assert image.size == (128, 160)


def test_publish_layout_without_pushing(carded, tmp_path):
    folder = export_version(open_version(carded), tmp_path / "dist")
    assert folder.name == f"smoke-{carded.name}"
    for entry in open_version(carded).info.files:
        assert (folder / entry.path).read_bytes() == (carded / entry.path).read_bytes()
    assert (folder / CARD_FILE).is_file() and (folder / "figures" / "samples.png").is_file()
    assert check_card(open_version(folder)) == []


def test_push_refuses_offline_or_without_token_before_writing(carded, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    with pytest.raises(PublishError, match="offline"):
        push_preflight("org/name")
    monkeypatch.delenv("HF_HUB_OFFLINE")
    monkeypatch.delenv("HF_TOKEN", raising=False)
    monkeypatch.setenv("HF_HOME", str(tmp_path / "hf-home"))  # no stored token
    dist = tmp_path / "dist"
    assert main(["publish", "--data", str(carded), "--dist", str(dist), "--push", "org/name"]) == 2
    assert "no Hugging Face token" in capsys.readouterr().err
    assert not dist.exists()
    with pytest.raises(PublishError, match="not a hub repo id"):
        push_preflight("no-slash")


def test_verify_checks_the_image_mirror(carded, tmp_path):
    import pyarrow.parquet as pq

    from datacards.verify import verify_version

    copy = tmp_path / carded.name
    shutil.copytree(carded, copy)
    assert verify_version(copy).ok
    mirror = sorted((copy / "images").glob("train-*.parquet"))[0]
    pq.write_table(pq.read_table(mirror).slice(1), mirror)
    problems = verify_version(copy).problems
    assert any("images/: 1 detected cells missing from the mirror" in p for p in problems)
    assert any(p.startswith(f"images/{mirror.name}: sha256 mismatch") for p in problems)


def test_render_path_row_reads_old_and_full_frame_configs():
    from datacards.sections import render_path

    old = {"camera": {"width": 640}, "face": {"roi_scale": 3.0}}  # versions made before camera.window existed
    assert render_path(old).startswith("full frame")
    full = {"camera": {"window": "full", "window_scale": 2.5}, "face": {"roi_scale": 1.8}}
    assert render_path(full) == "full frame; detection in a window 1.8 face heights wide"


def test_a_research_only_version_says_so_and_is_not_pushed_without_the_flag(smoke_copy, tmp_path, capsys):
    """A version built from the thesis pack: its card says research-only, and `publish --push` refuses it."""
    from core.files import json_text
    from datacards.card import front_matter
    from pipelines.assets.humans import PACK_LICENSE
    from schemas.info import INFO_FILE

    info = json.loads((smoke_copy / INFO_FILE).read_text())
    info["assets"]["humans"].update(source="pack", license=PACK_LICENSE, publishable=False)
    (smoke_copy / INFO_FILE).write_text(json_text(info, indent=2))
    assert front_matter(open_version(smoke_copy))["license_name"] == "research-only"
    from datacards.card import render_card

    limits = render_card(open_version(smoke_copy), []).split("## Limitations and biases")[1]
    assert "**Research-only assets.**" in limits and "33 MakeHuman characters" in limits
    assert main(["publish", "--data", str(smoke_copy), "--dist", str(tmp_path / "dist"), "--push", "org/x"]) == 2
    err = capsys.readouterr().err
    assert err.count("error:") == 1 and "research-only" in err and "--research-only" in err
    assert not (tmp_path / "dist").exists()
