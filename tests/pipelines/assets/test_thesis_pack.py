"""One thesis pack for everyone: activeface-humans rebuilds the pack behind the thesis-pack versions, byte for byte.

The pack was first made from a partial snapshot of the thesis repository (3 PROTOs and 27 textures
missing); pipelines/assets/thesis_pack.json lists the files it was made from, by git blob id, so a
full clone converts to the same pack. Tests that need the pack or a clone skip where they are absent.
"""

import json
import os
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from pipelines import humans_cli
from pipelines.assets.humans import HumanPack
from pipelines.assets.proto import ProtoError, ThesisSource, convert_protos, convert_texture, git_blob_sha1, skin_substitute
from tests.conftest import REPO, THESIS_CHECKOUT_ENV, needs_thesis_checkout, needs_thesis_pack, thesis_pack_dir
from tests.protos import make_thesis_checkout


def files_of(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_the_readme_gives_the_thesis_pack_hash():
    assert ThesisSource.load().pack_hash in (REPO / "README.md").read_text()


@needs_thesis_pack
def test_the_pack_the_thesis_configs_read_is_the_thesis_pack():
    assert HumanPack(thesis_pack_dir()).pack_hash == ThesisSource.load().pack_hash


@needs_thesis_pack
@needs_thesis_checkout
def test_the_converter_rebuilds_the_thesis_pack_byte_for_byte(tmp_path, monkeypatch):
    from pipelines.config import load_config
    from pipelines.dataset import resolve_inputs

    out = tmp_path / "humans"
    assert humans_cli.main(["--from", os.environ[THESIS_CHECKOUT_ENV], "--out", str(out), "--quiet"]) == 0
    shared, converted = files_of(thesis_pack_dir()), files_of(out)
    assert sorted(set(shared) - set(converted)) == ["README.md"]  # the pack's own notes; docs/humans.md has ours
    assert not set(converted) - set(shared)
    assert [name for name in converted if converted[name] != shared[name]] == []
    ids = {}
    for pack in (thesis_pack_dir(), out):
        monkeypatch.setenv("ACTIVEFACE_HUMANS", str(pack))
        ids[pack] = [resolve_inputs(load_config(REPO / "configs" / f"{n}.toml")).version_id for n in ("policy_thesis", "thesis")]
    assert ids[out] == ids[thesis_pack_dir()]


def manifest_of(protos: Path, skip: set[str] = frozenset()) -> ThesisSource:
    files = {p.relative_to(protos).as_posix(): git_blob_sha1(p) for p in sorted(protos.rglob("*")) if p.is_file()}
    return ThesisSource("test", "0" * 40, "Webots_Files/protos", "", {k: v for k, v in files.items() if k not in skip}, {9: "not here"})


def test_a_manifest_reads_only_its_files_and_checks_their_bytes(tmp_path):
    root, _ = make_thesis_checkout(tmp_path / "thesis")
    protos = root / "Webots_Files" / "protos"
    source = manifest_of(protos)
    assert source.recognises(protos)
    convert_protos(protos, tmp_path / "snapshot", log=lambda m: None, source=source)
    # what a full clone adds beside the listed files: another human and the missing skin of human 2
    (protos / "human_05_standing.proto").write_bytes((protos / "human_04_standing.proto").read_bytes())
    Image.new("RGB", (8, 8), (1, 2, 3)).save(protos / "textures" / "missing_skin_diffuse.png")
    convert_protos(protos, tmp_path / "clone", log=lambda m: None, source=source)
    assert files_of(tmp_path / "clone") == files_of(tmp_path / "snapshot")
    summary = json.loads((tmp_path / "clone" / "summary.json").read_text())
    assert [m["human"] for m in summary] == [1, 2, 3, 4, 9] and summary[-1] == {"human": 9, "error": "not here"}
    convert_protos(protos, tmp_path / "all", log=lambda m: None)  # no manifest: every file counts
    assert HumanPack(tmp_path / "all").ids == [1, 2, 3, 4, 5]
    (protos / "human_03_standing.proto").write_text((protos / "human_03_standing.proto").read_text() + "\n")
    with pytest.raises(ProtoError, match=r"human_03_standing.proto: other bytes .* check out commit 000000000000"):
        source.check(protos)
    (protos / "human_03_standing.proto").unlink()
    with pytest.raises(ProtoError, match=r"human_03_standing.proto: missing, but the thesis pack is made from it"):
        source.check(protos)


def test_the_command_says_whether_it_wrote_the_thesis_pack(tmp_path, capsys):
    root, _ = make_thesis_checkout(tmp_path / "thesis")
    assert humans_cli.main(["--from", str(root), "--out", str(tmp_path / "pack"), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "not the thesis pack: these are not the thesis repository's files" in out
    pack_hash = HumanPack(tmp_path / "pack").pack_hash
    assert f"pack hash {pack_hash[:12]}" in out
    assert humans_cli.main(["--hash", str(tmp_path / "pack")]) == 0
    assert capsys.readouterr().out.startswith(f"{pack_hash}  {tmp_path / 'pack'} (4 humans; not the thesis pack")


def test_a_missing_skin_takes_the_nearest_age_of_the_same_tone_and_gender():
    skins = ["middleage_lightskinned_female_diffuse2.png", "middleage_lightskinned_male_diffuse.png",
             "middleage_lightskinned_male_diffuse2.png", "old_darkskinned_male_diffuse.png",
             "young_lightskinned_female_diffuse2.png", "young_lightskinned_female_diffuse3.png"]
    assert skin_substitute("old_lightskinned_female_diffuse.png", skins) == "middleage_lightskinned_female_diffuse2.png"
    assert skin_substitute("old_lightskinned_male_diffuse.png", skins) == "middleage_lightskinned_male_diffuse.png"
    assert skin_substitute("young_darkskinned_male_diffuse.png", skins) == "old_darkskinned_male_diffuse.png"
    assert skin_substitute("anything.png", []) is None


@pytest.mark.parametrize("transparent, expected", [(1, "jpg"), (600, "png"), (0, "jpg")])
def test_alpha_is_kept_where_enough_texels_are_not_opaque(tmp_path, transparent, expected):
    pixels = np.full((64, 64, 4), 200, np.uint8)
    pixels[..., 3] = 255
    pixels.reshape(-1, 4)[:transparent, 3] = 156  # a few stray texels (the braid hair's) or a real cut-out
    Image.fromarray(pixels, "RGBA").save(tmp_path / "tex.png")
    (tmp_path / "out").mkdir()
    name, alpha, size = convert_texture(tmp_path / "tex.png", tmp_path / "out", "hair")
    assert name == f"tex_64.{expected}" and alpha == (expected == "png") and size == [64, 64]
    assert Image.open(tmp_path / "out" / name).mode == ("RGBA" if alpha else "RGB")
