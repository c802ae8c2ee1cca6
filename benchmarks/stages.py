"""`make policy`'s stages around the sweep, each against the code it replaced, side by side in one process.

    python -m benchmarks.stages                    # writes benchmarks/results/stages.json
    python -m benchmarks.stages --scenes 300 --cells 200

1. tables: scene tars of the sizes `make policy` writes (per sample: face.jpg ~4.0 kB, depth.png
   ~5.6 kB, json ~0.5 kB, random bytes) merged into one split's shards by `pipelines.writers._write_shards`
   (header walk and block copy) and by webdataset's ShardWriter fed by `read_samples` (decode and
   re-encode every sample). Both must give the same bytes.
2. shard index and sample counts (the train stage's ShardIndex, the tables' file entries): the
   header walker `schemas.samples.tar_members` against tarfile, on those shards; the same answers.
3. the depth rule's face depth (the crop cache computes it for every crop): the order statistic on
   uint16 millimetres against float64 metres, on 4,000 random 160x128 depth crops; the same bits.
Best of `--runs` each.
"""

from __future__ import annotations

import argparse
import random
import shutil
import tarfile
import tempfile
import time
from pathlib import Path

import numpy as np
import webdataset as wds

from benchmarks.results import RESULTS, write_result
from pipelines.config import load_config
from pipelines.writers import SCENE_FIX, TAR_MTIME, _write_shards, scene_dir
from schemas.info import SHARDS_DIR
from schemas.samples import members, read_samples, sample_count, sample_key, scan_shard

MEMBER_BYTES = {"face.jpg": 4023, "depth.png": 5650, "json": 516}  # means of a make-policy shard


def write_scenes(root: Path, scenes: int, cells: int, seed: int = 0) -> None:
    rng = random.Random(seed)
    for scene_id in range(scenes):
        samples = [{"__key__": sample_key(scene_id, i // 20, i % 20),
                    **{m: rng.randbytes(int(n * rng.uniform(0.7, 1.3))) for m, n in MEMBER_BYTES.items()}}
                   for i in range(cells)]
        folder = scene_dir(root, scene_id)
        folder.mkdir(parents=True)
        with wds.TarWriter(str(folder / "samples.tar"), mtime=TAR_MTIME) as sink:  # as write_scene_result writes it
            for sample in samples:
                sink.write(sample)


def reference_shards(root: Path, out: Path, scene_ids: list[int], output) -> list[Path]:
    """The replaced writer: decode each scene tar into samples, re-encode them through ShardWriter."""
    out.mkdir(exist_ok=True)
    with wds.ShardWriter(str(out / "%06d.tar"), maxcount=output.shard_max_count, maxsize=output.shard_max_bytes,
                         verbose=0, mtime=TAR_MTIME) as sink:
        for scene_id in scene_ids:
            for sample in read_samples(scene_dir(root, scene_id) / "samples.tar", SCENE_FIX):
                sink.write(sample)
    return sorted(out.glob("*.tar"))


def tarfile_index(path: Path) -> dict:
    """scan_shard as it was: tarfile builds a TarInfo per member."""
    samples: dict = {}
    with tarfile.open(path, "r:") as tar:
        for key, member, info in members(tar):
            samples.setdefault(key, {})[member] = (info.offset_data, info.size)
    return samples


def tarfile_count(path: Path) -> int:
    with tarfile.open(path) as tar:
        return len({key for key, _, _ in members(tar)})


def face_depth_side_by_side(runs: int) -> dict:
    from training.policies.parallax import ParallaxRule

    rng = np.random.default_rng(0)
    depth_mm = rng.integers(0, 6000, size=(4000, 160, 128)).astype(np.uint16)
    metres = depth_mm.astype(np.float64) / 1000.0
    rule = ParallaxRule()
    mm_s, from_mm = best_of(runs, lambda: rule.face_depth(metres, depth_mm))
    m_s, from_m = best_of(runs, lambda: rule.face_depth(metres))
    return {"crops": len(depth_mm), "uint16_seconds": round(mm_s, 3), "float64_seconds": round(m_s, 3),
            "speedup": round(m_s / mm_s, 2), "bit_identical": bool(np.array_equal(from_mm, from_m, equal_nan=True))}


def best_of(runs: int, work) -> tuple[float, object]:
    times, files = [], []
    for _ in range(runs):
        start = time.perf_counter()
        files = work()
        times.append(time.perf_counter() - start)
    return min(times), files


def get_args_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", type=int, default=150, help="scene tars (default: %(default)s)")
    parser.add_argument("--cells", type=int, default=200, help="samples per scene (default: %(default)s, a 20x10 half grid)")
    parser.add_argument("--runs", type=int, default=3, help="best of this many runs each (default: %(default)s)")
    parser.add_argument("--out", type=Path, default=RESULTS / "stages.json")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = get_args_parser().parse_args(argv)
    output = load_config(None).output
    root = Path(tempfile.mkdtemp(prefix="activeface-bench-tables-"))
    try:
        write_scenes(root, args.scenes, args.cells)
        (root / SHARDS_DIR).mkdir()
        ids = list(range(args.scenes))
        copy_s, copied = best_of(args.runs, lambda: _write_shards(root, "train", ids, output))
        encode_s, encoded = best_of(args.runs, lambda: reference_shards(root, root / "reference", ids, output))
        identical = [p.read_bytes() for p in copied] == [p.read_bytes() for p in encoded]
        samples = args.scenes * args.cells
        walk_s, walked = best_of(args.runs, lambda: [scan_shard(p) for p in copied])
        tar_s, read = best_of(args.runs, lambda: [tarfile_index(p) for p in copied])
        count_s, counts = best_of(args.runs, lambda: [sample_count(p) for p in copied])
        tar_count_s, tar_counts = best_of(args.runs, lambda: [tarfile_count(p) for p in copied])
        result = {
            "tables": {
                "what": "one split's shards from scene tars: block copy (pipelines.writers) vs decode + ShardWriter re-encode",
                "scenes": args.scenes, "samples": samples, "shards": len(copied), "bytes": sum(p.stat().st_size for p in copied),
                "copy_seconds": round(copy_s, 3), "reencode_seconds": round(encode_s, 3),
                "copy_us_per_sample": round(copy_s / samples * 1e6, 1), "reencode_us_per_sample": round(encode_s / samples * 1e6, 1),
                "speedup": round(encode_s / copy_s, 2), "byte_identical": identical,
            },
            "shard_index": {"walker_seconds": round(walk_s, 3), "tarfile_seconds": round(tar_s, 3), "speedup": round(tar_s / walk_s, 2),
                            "same_index": walked == read},
            "sample_count": {"walker_seconds": round(count_s, 3), "tarfile_seconds": round(tar_count_s, 3),
                             "speedup": round(tar_count_s / count_s, 2), "same_counts": counts == tar_counts},
            "face_depth": face_depth_side_by_side(args.runs),
        }
        identical = identical and walked == read and counts == tar_counts and result["face_depth"]["bit_identical"]
    finally:
        shutil.rmtree(root, ignore_errors=True)
    write_result(result, args.out)
    return 0 if identical else 1


if __name__ == "__main__":
    raise SystemExit(main())
