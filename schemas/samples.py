"""The WebDataset sample contract: keys, member names, crop encoding, and the one tar reader.

    from schemas.samples import sample_key, parse_key, read_samples, scan_shard, FACE, DEPTH, META
    sample_key(12, gy=3, gx=7)                         # 's000012_y03_x07'
    parse_key("s000012_y03_x07")                       # (12, 3, 7)
    samples = read_samples(Path("shards/train-000000.tar"))   # [{"__key__": ..., "face.jpg": b..., ...}]
    where = scan_shard("shards/train-000000.tar")      # {key: {member: (offset, size)}}, headers only
    sample_blocks("samples.tar")                       # [(start, end, member bytes)] per sample, for byte copies

A sample is one detected grid cell: `face.jpg` (RGB crop), `depth.png` (16-bit depth in
millimetres, same crop) and `json` (the cell's score row). A member's name is the key,
a dot, and the member name; keys hold no dot, since WebDataset splits on the first one.
"""

from __future__ import annotations

import os
import re
import tarfile
from typing import Iterator

import numpy as np

from core.errors import UserError

FACE, DEPTH, META = "face.jpg", "depth.png", "json"
MEMBERS = (FACE, DEPTH, META)
CROPS = (FACE, DEPTH)
KEY_PATTERN = re.compile(r"s(\d{6})_y(\d{2})_x(\d{2})")
PNG_COMPRESSION = 6  # zlib level: the size PIL wrote (level 1: +30 % bytes; benchmarks/results/images.json)
FAST_PNG_COMPRESSION = 4  # face.fast_png: the same pixels, ~1/2 the encode time for ~7 % more bytes (benchmarks/results/depth_png.json)
SIGNATURES = {FACE: (b"\xff\xd8", b"\xff\xd9"), DEPTH: (b"\x89PNG\r\n\x1a\n", b"IEND\xaeB`\x82")}  # (head, tail)


class ShardError(UserError):
    """A sample tar is unreadable, truncated or holds a key twice (the message names the file)."""


def sample_key(scene_id: int, gy: int, gx: int) -> str:
    """WebDataset key of a cell; no dots, since WebDataset splits keys on the first dot."""
    if not (0 <= scene_id < 1_000_000 and 0 <= gy < 100 and 0 <= gx < 100):
        raise ValueError(f"key fields out of range: scene_id={scene_id}, gy={gy}, gx={gx}")
    return f"s{scene_id:06d}_y{gy:02d}_x{gx:02d}"


def parse_key(key: str) -> tuple[int, int, int]:
    """Inverse of sample_key: (scene_id, gy, gx)."""
    match = KEY_PATTERN.fullmatch(key)
    if match is None:
        raise ValueError(f"{key!r} is not a sample key like 's000012_y03_x07'")
    scene_id, gy, gx = (int(g) for g in match.groups())
    return scene_id, gy, gx


# ---- encoding and decoding of the crops

def encode_face(rgb: np.ndarray, quality: int) -> bytes:
    """face.jpg of an (H, W, 3) uint8 RGB crop (baseline JPEG, 4:2:0; the bytes PIL writes for the same pixels)."""
    import cv2

    ok, data = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise ValueError(f"cannot encode a {rgb.shape} {rgb.dtype} crop as JPEG")
    return data.tobytes()


def encode_depth(depth_mm: np.ndarray, level: int = PNG_COMPRESSION) -> bytes:
    """depth.png of an (H, W) uint16 millimetre crop (16-bit greyscale PNG, lossless, zlib `level`)."""
    import cv2

    if depth_mm.dtype != np.uint16 or depth_mm.ndim != 2:
        raise ValueError(f"a depth crop is (H, W) uint16 millimetres, not {depth_mm.shape} {depth_mm.dtype}")
    ok, data = cv2.imencode(".png", depth_mm, [cv2.IMWRITE_PNG_COMPRESSION, int(level)])
    if not ok:
        raise ValueError(f"cannot encode a {depth_mm.shape} depth crop as PNG")
    return data.tobytes()


def depth_millimetres(depth_m: np.ndarray) -> np.ndarray:
    """Depth in metres as the uint16 millimetres depth.png stores (clipped to 0..65.535 m)."""
    return np.clip(np.asarray(depth_m) * 1000.0, 0, 65535).astype(np.uint16)


def _decode(data: bytes, flags: int) -> np.ndarray | None:
    """cv2.imdecode without OpenCV's own WARN / ERROR lines: a failure is None, which the caller reports once."""
    import cv2

    level = cv2.utils.logging.getLogLevel()
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)
    try:
        return cv2.imdecode(np.frombuffer(data, np.uint8), flags)
    finally:
        cv2.utils.logging.setLogLevel(level)


def decode_face(data: bytes) -> np.ndarray:
    """(H, W, 3) uint8 RGB of face.jpg bytes; ValueError if they are not an image."""
    import cv2

    bgr = _decode(data, cv2.IMREAD_COLOR) if is_whole(FACE, data) else None
    if bgr is None:  # OpenCV decodes a truncated JPEG without complaint: the end marker is checked first
        raise ValueError(f"{FACE} is not a whole JPEG")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def decode_depth(data: bytes) -> np.ndarray:
    """(H, W) uint16 millimetres of depth.png bytes; ValueError if they are not a 16-bit image."""
    import cv2

    depth = _decode(data, cv2.IMREAD_UNCHANGED) if is_whole(DEPTH, data) else None
    if depth is None or depth.dtype != np.uint16 or depth.ndim != 2:
        raise ValueError(f"{DEPTH} is not a valid 16-bit PNG")
    return depth


def is_whole(member: str, data: bytes) -> bool:
    """`data` starts and ends with the signature of its member's format (face.jpg: JPEG, depth.png: PNG)."""
    head, tail = SIGNATURES[member]
    return len(data) >= len(head) + len(tail) and data.startswith(head) and data.endswith(tail)


# ---- the tar reader

def members(tar: tarfile.TarFile) -> Iterator[tuple[str, str, tarfile.TarInfo]]:
    """(key, member name, header) of each regular file, in file order."""
    for info in tar:
        if info.isfile():
            key, _, member = info.name.partition(".")
            yield key, member, info


def read_samples(path: str | os.PathLike, fix: str = "rebuild the version (make dataset)") -> list[dict]:
    """Samples of a tar in file order, grouped by key: [{"__key__": key, member: bytes, ...}]."""
    samples: list[dict] = []
    try:
        with tarfile.open(path) as tar:
            for key, member, info in members(tar):
                if not samples or samples[-1]["__key__"] != key:
                    samples.append({"__key__": key})
                samples[-1][member] = tar.extractfile(info).read()
    except (tarfile.TarError, OSError, ValueError) as exc:
        raise ShardError(f"{path}: corrupt sample tar ({exc}); {fix}") from exc
    return samples


BLOCK = tarfile.BLOCKSIZE


def tar_members(path: str | os.PathLike, fix: str) -> Iterator[tuple[int, str, int, int]]:
    """(header offset, member name, data offset, size) of each member of a tar, in file order, read from its
    headers alone: plain files, each optionally behind one PAX header, as webdataset's TarWriter writes them
    (its float mtime gives every member a PAX header). 4-5x faster than tarfile, which builds a TarInfo each
    (benchmarks/results/stages.json).

    ShardError (naming the file, then `fix`): a header with a bad checksum or of another type, data that runs
    past the end, no end-of-archive block, anything but zero blocks after it."""
    def corrupt(why: str) -> ShardError:
        return ShardError(f"{path}: corrupt tar ({why}); {fix}")

    try:
        size = os.path.getsize(path)
        with open(path, "rb") as fh:
            offset = 0
            while True:
                start, header = offset, fh.read(BLOCK)
                if len(header) < BLOCK:
                    raise corrupt(f"it breaks off at byte {offset}, before the end-of-archive block")
                if not header.strip(b"\0"):
                    if fh.read().strip(b"\0"):
                        raise corrupt(f"unreadable data after byte {offset}")
                    return
                kind, name, length = _header(header)
                records: dict[bytes, bytes] = {}
                if kind == b"x":  # a PAX header: its records, then the member's own header
                    records = _pax_records(fh.read(_padded(length))[:length])
                    offset += BLOCK + _padded(length)
                    kind, name, length = _header(fh.read(BLOCK))
                if kind not in (b"0", b"\0"):
                    raise corrupt(f"byte {offset}: not the header of a plain file")
                name = records.get(b"path", name).decode("utf-8", "replace")
                length = int(records.get(b"size", length))
                if offset + BLOCK + length > size:
                    raise corrupt(f"{name} runs past the end of the file")
                yield start, name, offset + BLOCK, length
                offset += BLOCK + _padded(length)
                fh.seek(offset)
    except (OSError, ValueError) as exc:
        raise corrupt(str(exc)) from exc


def _padded(length: int) -> int:
    return -(-length // BLOCK) * BLOCK


def _header(header: bytes) -> tuple[bytes | None, bytes, int]:
    """(type flag, name, size) of a ustar header with a valid checksum; type None when it is not one."""
    try:
        checksum = int(header[148:156].replace(b"\0", b" ").strip() or b"0", 8)
        size = int(header[124:136].replace(b"\0", b" ").strip() or b"0", 8)
    except ValueError:
        return None, b"", 0
    if len(header) < BLOCK or checksum != sum(header[:148]) + 8 * 32 + sum(header[156:]):
        return None, b"", 0
    name, prefix = header[:100].rstrip(b"\0"), header[345:500].rstrip(b"\0")
    return header[156:157], (prefix + b"/" + name if prefix else name), size


def _pax_records(data: bytes) -> dict[bytes, bytes]:
    """`<length> <key>=<value>\\n` records of a PAX header."""
    records, i = {}, 0
    while i < len(data):
        space = data.index(b" ", i)
        length = int(data[i:space])
        key, _, value = data[space + 1:i + length - 1].partition(b"=")
        records[key] = value
        i += length
    return records


def sample_blocks(path: str | os.PathLike, fix: str = "rebuild the version (make dataset)") -> list[tuple[int, int, int]]:
    """(start, end, member bytes) of each sample's contiguous run of tar blocks (headers and padded data), in
    file order, from the headers only (tar_members); ShardError also when a sample's members are not one run."""
    blocks: list[tuple[int, int, int]] = []
    seen: set[str] = set()
    last = None
    for start, name, data, length in tar_members(path, fix):
        key, end = name.partition(".")[0], data + _padded(length)
        if key == last:
            blocks[-1] = (blocks[-1][0], end, blocks[-1][2] + length)
        elif key in seen:
            raise ShardError(f"{path}: corrupt tar (sample {key}'s members are not one run); {fix}")
        else:
            seen.add(key)
            last = key
            blocks.append((start, end, length))
    return blocks


def sample_count(path: str | os.PathLike) -> int:
    """Distinct keys in a tar (headers only, tar_members)."""
    return len({name.partition(".")[0] for _, name, _, _ in tar_members(path, "rebuild the version (make dataset)")})


def scan_shard(path: str | os.PathLike) -> dict[str, dict[str, tuple[int, int]]]:
    """{key: {member: (data offset, size)}} of a tar shard, from its headers only (tar_members, which refuses
    broken headers, data past the end, trailing garbage); also refused: a member that appears twice."""
    samples: dict[str, dict[str, tuple[int, int]]] = {}
    for _, name, data, length in tar_members(path, "rebuild the version or delete and re-sweep it"):
        key, _, member = name.partition(".")
        if member in samples.setdefault(key, {}):
            raise ShardError(f"{path}: sample {key} appears twice in the shards ({name}); the version is "
                             "corrupt, `make verify` lists the problems")
        samples[key][member] = (data, length)
    return samples
