"""Tables-stage benchmark: the split's shards by byte copy vs by re-encoding every sample.

    python -m benchmarks.tables                    # writes benchmarks/results/tables.json
    python -m benchmarks.tables --scenes 300 --cells 200

Scene tars of the sizes `make policy` writes (per sample: face.jpg ~4.0 kB, depth.png ~5.6 kB,
json ~0.5 kB, random bytes) are merged into shards twice in one process, best of 3 each:
by `pipelines.writers._write_shards` (header scan and block copy) and by the reference it replaced,
webdataset's ShardWriter fed by `read_samples` of each scene tar. Both must give the same bytes.
"""

from __future__ import annotations

import argparse
import random
import shutil
import tempfile
import time
from pathlib import Path

import webdataset as wds

from benchmarks.results import RESULTS, write_result
from pipelines.config import load_config
from pipelines.writers import SCENE_FIX, TAR_MTIME, _write_shards, scene_dir
from schemas.info import SHARDS_DIR
from schemas.samples import read_samples, sample_key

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


def best_of(runs: int, work) -> tuple[float, list[Path]]:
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
    parser.add_argument("--out", type=Path, default=RESULTS / "tables.json")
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
        result = {
            "what": "one split's shards from scene tars: block copy (pipelines.writers) vs decode + ShardWriter re-encode",
            "scenes": args.scenes, "samples": samples, "shards": len(copied),
            "bytes": sum(p.stat().st_size for p in copied),
            "copy_seconds": round(copy_s, 3), "reencode_seconds": round(encode_s, 3),
            "copy_us_per_sample": round(copy_s / samples * 1e6, 1), "reencode_us_per_sample": round(encode_s / samples * 1e6, 1),
            "speedup": round(encode_s / copy_s, 2), "byte_identical": identical,
        }
    finally:
        shutil.rmtree(root, ignore_errors=True)
    write_result(result, args.out)
    return 0 if identical else 1


if __name__ == "__main__":
    raise SystemExit(main())
