"""The crop reader: shard index and bad shards, 16-bit depth, augmentation geometry and seeds."""

import io
import tarfile

import cv2
import numpy as np
import pytest
import torch

from schemas.samples import ShardError
from training.crops.reader import DEPTH_MAX_MM, PERSPECTIVE_P, ShardIndex, augment, decode_crops, load_crops


def encode(image: np.ndarray, depth: np.ndarray) -> tuple[bytes, bytes]:
    ok_face, face = cv2.imencode(".jpg", cv2.cvtColor(image, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 100])
    ok_depth, png = cv2.imencode(".png", depth)
    assert ok_face and ok_depth
    return face.tobytes(), png.tobytes()


def perspective_seed() -> int:
    """A seed whose draws include the perspective warp (and no blur, to keep the marked pixel sharp)."""
    for seed in range(1000):
        rng = np.random.default_rng(seed)
        rng.uniform(size=3), rng.uniform()
        if rng.random() >= 0.3 and rng.random() < PERSPECTIVE_P:
            return seed
    raise AssertionError("no seed draws a perspective")


def test_the_perspective_moves_a_marked_pixel_to_the_same_place_in_face_and_depth():
    image = np.zeros((160, 128, 3), np.uint8)
    depth = np.full((160, 128), 2000, np.uint16)
    for r, c in ((12, 14), (140, 110), (80, 64)):
        image[r - 1:r + 2, c - 1:c + 2] = 255
        depth[r - 1:r + 2, c - 1:c + 2] = 1000
        warped_image, warped_depth = augment(image, depth, perspective_seed())
        bright = np.argwhere(warped_image.max(axis=2) > 200)
        near = np.argwhere(warped_depth < 1500)
        assert len(bright) and len(near)
        assert np.abs(bright.mean(0) - near.mean(0)).max() <= 1.0
        image[:], depth[:] = 0, 2000
    assert set(np.unique(warped_depth)) <= {1000, 2000, DEPTH_MAX_MM}  # nearest neighbour: no mixed depths


def test_decoding_keeps_16_bit_depth_exact_and_resizes_by_nearest_neighbour():
    rng = np.random.default_rng(0)
    depth = rng.integers(500, 3999, (160, 128)).astype(np.uint16)
    face, png = encode(rng.integers(0, 255, (160, 128, 3)).astype(np.uint8), depth)
    _, full = load_crops(face, png)
    assert (full == depth).all()
    image, small = load_crops(face, png, (80, 64))
    assert image.shape == (80, 64, 3) and (small == depth[::2, ::2]).all()
    normalised, target = decode_crops(face, png, size=(80, 64))
    assert normalised.shape == (3, 80, 64) and torch.allclose(target[0], torch.from_numpy(small / DEPTH_MAX_MM).float())


def test_augmentation_depends_only_on_the_seed():
    rng = np.random.default_rng(1)
    face, png = encode(rng.integers(0, 255, (160, 128, 3)).astype(np.uint8), rng.integers(500, 3999, (160, 128)).astype(np.uint16))
    a, b, c = decode_crops(face, png, 7), decode_crops(face, png, 7), decode_crops(face, png, 8)
    assert torch.equal(a[0], b[0]) and torch.equal(a[1], b[1]) and not torch.equal(a[0], c[0])


def test_shard_index_reads_by_key_and_refuses_duplicates_and_damage(tmp_path):
    def shard(path, keys):
        with tarfile.open(path, "w") as tar:
            for key in keys:
                for suffix, data in (("face.jpg", b"F" + key.encode()), ("depth.png", b"D" + key.encode())):
                    info = tarfile.TarInfo(f"{key}.{suffix}")
                    info.size = len(data)
                    tar.addfile(info, io.BytesIO(data))
        return str(path)

    a, b = shard(tmp_path / "a.tar", ["k1", "k2"]), shard(tmp_path / "b.tar", ["k3"])
    index = ShardIndex([a, b])
    assert index.read("k3") == (b"Fk3", b"Dk3") and index.url_of("k1") == a
    with pytest.raises(ShardError, match="appears twice"):
        ShardIndex([a, shard(tmp_path / "c.tar", ["k2"])])
    data = open(a, "rb").read()
    broken = tmp_path / "broken.tar"
    broken.write_bytes(data[:1500] + b"\x00garbage" * 200)
    with pytest.raises(ShardError, match="broken.tar"):
        ShardIndex([str(broken)])
