"""activeface-humans: Webots PROTO humans into the pack format, round trip through a PROTO written here."""


import numpy as np
import pytest

from core.errors import ArgumentError
from pipelines import humans_cli
from pipelines.assets.humans import HumanPack
from pipelines.assets.proto import ProtoError, convert_protos, parse_proto, part_kind
from tests.protos import make_thesis_checkout


@pytest.fixture(scope="module")
def thesis_checkout(tmp_path_factory):
    return make_thesis_checkout(tmp_path_factory.mktemp("thesis"))


def test_kinds_follow_the_material_names():
    assert [part_kind(n) for n in ("BODY_MIDDLEAGE_ASIAN_MALE", "EYELASHES_EYLASHES", "HIGH_POLY_EYEBLUE", "EYEBROW_EYEBROW",
                                   "SHOES_SHOES", "AFRO_AFRO", "LONG_LONG", "MALE_CASUALSUIT_MALE_CASUALSUIT",
                                   "GLASSES_LIBRARY_MALE_LAMBERT_SG_MATERIAL", "MOUSTACHE_MATERIALMATERIAL")] == \
        ["body", "eyelashes", "eye", "eyebrows", "shoe", "hair", "hair", "clothes", "glasses", "moustache"]


def test_command_writes_a_pack_the_sweep_reads(thesis_checkout, tmp_path, capsys):
    root, originals = thesis_checkout
    out = tmp_path / "humans"
    assert humans_cli.main(["--from", str(root), "--out", str(out), "--quiet"]) == 0
    assert "research-only" in capsys.readouterr().out
    pack = HumanPack(out)
    assert pack.ids == [1, 2, 3, 4]  # Mavic2Pro.proto is not a human
    human = pack.load(1)
    assert [p.kind for p in human.parts] == ["body", "eye", "eyebrows"]  # the pack's draw order
    meta = pack.meta(1)
    body = np.load(out / "human_01" / meta["shapes"][0]["file"])
    # one vertex per (coordinate, texture coordinate) pair: the positions are the PROTO's, in metres
    assert np.allclose(np.unique(body["vert"], axis=0), np.unique(originals[1], axis=0), atol=2e-6)
    assert meta["shapes"][0]["texture"].endswith(".jpg") and not meta["shapes"][0]["tex_alpha"]
    assert meta["shapes"][2]["texture"].endswith(".png") and meta["shapes"][2]["tex_alpha"]  # brows keep their alpha
    assert pack.meta(2)["shapes"][0].get("tex_substitute")  # a missing skin takes the nearest available one
    assert np.allclose(np.linalg.norm(body["normal"], axis=1), 1, atol=1e-4)


def test_refusals_leave_nothing(thesis_checkout, tmp_path):
    root, _ = thesis_checkout
    with pytest.raises(ArgumentError) as refused:
        humans_cli.execute(humans_cli.get_args_parser().parse_args(["--from", str(tmp_path), "--out", str(tmp_path / "x")]))
    assert "human_XX_standing.proto" in str(refused.value) and not (tmp_path / "x").exists()
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "keep.txt").write_text("mine")
    assert humans_cli.main(["--from", str(root), "--out", str(busy)]) == 2
    assert [p.name for p in busy.iterdir()] == ["keep.txt"]


def test_warm_builds_anny_s_model_and_takes_no_paths(tmp_path, capsys):
    assert humans_cli.main(["--warm", "--out", str(tmp_path / "x")]) == 2
    assert humans_cli.main([]) == 2  # neither a conversion nor --warm
    err = capsys.readouterr().err
    assert "--warm and --hash take no --from, --out" in err and "pass --from" in err and not (tmp_path / "x").exists()
    assert humans_cli.main(["--warm"]) == 0  # anny's cache is built by make setup: seconds
    assert "anny model ready" in capsys.readouterr().out


def test_a_truncated_proto_names_the_file(tmp_path):
    path = tmp_path / "human_03_standing.proto"
    path.write_text("PROTO human_03_standing [ ] { Transform { children [ Shape { appearance DEF _BODY PBRAppearance { } "
                    "geometry IndexedFaceSet { coord Coordinate { point [ 0 0 0 1 0 ] } texCoord TextureCoordinate { point [ 0 0 ] } "
                    "coordIndex [ 0 0 0 -1 ] texCoordIndex [ 0 0 0 -1 ] } } ] } }")
    with pytest.raises(ProtoError, match="human_03_standing.proto.*multiple of 3"):
        parse_proto(path)
    with pytest.raises(ProtoError, match="no human_XX_standing.proto"):
        convert_protos(tmp_path / "nothing", tmp_path / "out")
