import numpy as np
import pytest

from pipelines.assets.humans import HumanPack, HumanPackError, facing_yaw


@pytest.fixture(scope="module")
def pack(converted_pack):
    return HumanPack(converted_pack)


def test_pack_lists_the_available_characters(pack):
    assert pack.ids == [1, 2, 3, 4]


@pytest.mark.parametrize("human_id", [1, 2, 4])
def test_loaded_human_faces_plus_x(pack, human_id):
    human = pack.load(human_id)
    body = next(p for p in human.parts if p.kind == "body")
    yaw = np.radians(human.yaw_deg)
    rot = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    eye = rot @ np.asarray(pack.meta(human_id)["eye_center"])
    assert abs(np.degrees(facing_yaw(body.vert, eye))) < 0.5
    assert 1.1 < human.face_center[2] < 1.9
    assert human.face_center[0] > eye[0]  # the face centre is taken on the face surface, in front of the eyes


def test_face_mask_covers_the_face_only(pack):
    human = pack.load(1)
    mask = human.face_mask
    assert 500 < len(mask.face) < 20000
    extent = mask.vert.max(axis=0) - mask.vert.min(axis=0)
    assert 0.08 < extent[1] < 0.22 and 0.1 < extent[2] < 0.25


def test_parts_are_in_draw_order_with_alpha_for_transparent_textures(pack):
    kinds = [p.kind for p in pack.load(1).parts]
    assert kinds.index("body") < kinds.index("eye") < kinds.index("eyebrows")
    brows = next(p for p in pack.load(1).parts if p.kind == "eyebrows")
    assert brows.alpha and brows.rgba[3] < 0.995


def test_missing_pack_names_the_path_and_the_fix(tmp_path):
    with pytest.raises(HumanPackError, match="ACTIVEFACE_HUMANS"):
        HumanPack(tmp_path / "nowhere")
    (tmp_path / "empty").mkdir()
    with pytest.raises(HumanPackError, match="holds no human_XX"):
        HumanPack(tmp_path / "empty")


def test_pack_hash_is_stable(pack):
    assert pack.pack_hash == HumanPack(pack.root).pack_hash


def test_truncated_mesh_and_broken_metadata_are_named(tmp_path, converted_pack):
    import shutil

    source = converted_pack
    shutil.copytree(source / "human_01", tmp_path / "human_01")
    shutil.copytree(source / "textures", tmp_path / "textures")
    pack = HumanPack(tmp_path)
    mesh = next((tmp_path / "human_01").glob("0_*.npz"))
    mesh.write_bytes(mesh.read_bytes()[:100])
    with pytest.raises(HumanPackError, match=mesh.name):
        pack.load(1)
    (tmp_path / "human_01" / "meta.json").write_text("{not json")
    with pytest.raises(HumanPackError, match="meta.json: unreadable"):
        pack.load(1)
