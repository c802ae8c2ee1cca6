"""The sample contract: keys, crop encoding (16-bit depth exact), the tar reader and its refusals."""

import io
import tarfile

import cv2
import numpy as np
import pytest

from schemas.samples import (
    DEPTH,
    FACE,
    META,
    ShardError,
    decode_depth,
    decode_face,
    depth_millimetres,
    encode_depth,
    encode_face,
    parse_key,
    read_samples,
    sample_blocks,
    sample_count,
    sample_key,
    scan_shard,
)


def test_key_format_and_round_trip():
    key = sample_key(12, gy=3, gx=17)
    assert key == "s000012_y03_x17"
    assert "." not in key  # WebDataset splits keys on the first dot
    assert parse_key(key) == (12, 3, 17)
    with pytest.raises(ValueError):
        parse_key("s12_y3_x17")
    with pytest.raises(ValueError):
        sample_key(1, gy=100, gx=0)


def test_crops_round_trip_depth_exactly_and_the_face_within_jpeg_loss():
    rng = np.random.default_rng(0)
    depth = rng.integers(0, 65536, (160, 128), dtype=np.uint16)
    np.testing.assert_array_equal(decode_depth(encode_depth(depth)), depth)
    face = np.zeros((160, 128, 3), np.uint8)
    face[:, :64] = (200, 30, 30)
    decoded = decode_face(encode_face(face, 95))
    assert decoded.shape == face.shape and np.abs(decoded.astype(int) - face).mean() < 2  # RGB order kept
    np.testing.assert_array_equal(depth_millimetres(np.array([[0.0012, 2.5, 70.0]])), [[1, 2500, 65535]])


def test_truncated_crops_do_not_decode():
    face = encode_face(np.full((16, 16, 3), 128, np.uint8), 90)
    depth = encode_depth(np.ones((16, 16), np.uint16))
    for decode, data in ((decode_face, face), (decode_depth, depth)):
        with pytest.raises(ValueError):
            decode(data[: len(data) // 2])
    eight_bit = cv2.imencode(".png", np.ones((16, 16), np.uint8))[1].tobytes()
    with pytest.raises(ValueError, match="16-bit"):
        decode_depth(eight_bit)  # an 8-bit PNG is not a depth crop
    with pytest.raises(ValueError, match="uint16"):
        encode_depth(np.ones((16, 16), np.float32))


def test_crops_decode_with_pil_as_datasets_and_webdataset_readers_do():
    from PIL import Image

    depth = np.arange(160 * 128, dtype=np.uint16).reshape(160, 128) * 3
    png = Image.open(io.BytesIO(encode_depth(depth)))
    assert png.mode in ("I;16", "I") and np.array_equal(np.asarray(png).astype(np.uint16), depth)
    face = np.full((160, 128, 3), (10, 120, 240), np.uint8)
    jpg = Image.open(io.BytesIO(encode_face(face, 90)))
    assert jpg.format == "JPEG" and jpg.mode == "RGB" and np.abs(np.asarray(jpg).astype(int) - face).max() <= 3


def _tar(path, members):
    with tarfile.open(path, "w") as tar:
        for name, data in members:
            info = tarfile.TarInfo(name)
            info.size = len(data)
            tar.addfile(info, io.BytesIO(data))


def test_reader_groups_members_by_key_and_the_index_finds_their_bytes(tmp_path):
    path = tmp_path / "train-000000.tar"
    _tar(path, [(f"s000001_y00_x00.{FACE}", b"F1"), (f"s000001_y00_x00.{DEPTH}", b"D1"), (f"s000001_y00_x00.{META}", b"{}"),
                (f"s000001_y00_x01.{FACE}", b"F2")])
    samples = read_samples(path)
    assert [s["__key__"] for s in samples] == ["s000001_y00_x00", "s000001_y00_x01"] and samples[0][DEPTH] == b"D1"
    assert sample_count(path) == 2
    where = scan_shard(path)
    offset, size = where["s000001_y00_x01"][FACE]
    assert path.read_bytes()[offset:offset + size] == b"F2"


def test_the_index_refuses_a_repeated_member_and_trailing_garbage(tmp_path):
    twice = tmp_path / "twice.tar"
    _tar(twice, [(f"s000001_y00_x00.{FACE}", b"a"), (f"s000001_y00_x00.{FACE}", b"b")])
    with pytest.raises(ShardError, match="appears twice"):
        scan_shard(twice)
    broken = tmp_path / "broken.tar"
    _tar(broken, [(f"s000001_y00_x00.{FACE}", b"a" * 600)])
    broken.write_bytes(broken.read_bytes()[:700])
    with pytest.raises(ShardError, match="broken.tar"):
        scan_shard(broken)
    with pytest.raises(ShardError, match="corrupt sample tar.*rebuild"):
        read_samples(broken)


def test_sample_blocks_are_each_sample_s_bytes_and_refuse_broken_tars(tmp_path):
    import webdataset as wds

    path = tmp_path / "samples.tar"
    samples = [{"__key__": "s000001_y00_x00", FACE: b"F" * 700, DEPTH: b"D"}, {"__key__": "s000001_y00_x01", FACE: b""}]
    with wds.TarWriter(str(path), mtime=0.0) as sink:  # float mtime: every member behind a PAX header
        for sample in samples:
            sink.write(sample)
    data = path.read_bytes()
    blocks = sample_blocks(path)
    assert [(end - start) % 512 for start, end, _ in blocks] == [0, 0] and blocks[0][0] == 0 and blocks[0][1] == blocks[1][0]
    assert [n for _, _, n in blocks] == [701, 0]
    with tarfile.open(fileobj=io.BytesIO(data[blocks[0][0]:blocks[0][1]] + bytes(1024))) as tar:
        assert {m.name: tar.extractfile(m).read() for m in tar} == {f"s000001_y00_x00.{DEPTH}": b"D", f"s000001_y00_x00.{FACE}": b"F" * 700}

    cases = {"checksum": data[:20] + b"X" + data[21:], "no end block": data[:blocks[1][1]], "runs past": data[:2000]}
    for why, broken in cases.items():
        path.write_bytes(broken)
        with pytest.raises(ShardError, match="samples.tar: corrupt tar"):
            sample_blocks(path)
    split = tmp_path / "split.tar"
    _tar(split, [(f"s000001_y00_x00.{FACE}", b"a"), (f"s000001_y00_x01.{FACE}", b"b"), (f"s000001_y00_x00.{DEPTH}", b"c")])
    with pytest.raises(ShardError, match="not one run"):
        sample_blocks(split)
