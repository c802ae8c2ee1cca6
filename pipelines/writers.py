"""Writers of a dataset version: per-scene work outputs, then the final tables and shards.

    write_scene_result(version_dir, result)    # atomic: a scene is done iff its folder exists
    done = finished_scenes(version_dir)
    files = finalize_tables(version_dir, config.output, scene_ids)  # scenes.parquet, scores/*.parquet, shards/*.tar

A sweep writes each scene into `.work/scene-NNNNNN/` (temp folder, then rename), so a
killed sweep resumes at the first unfinished scene. Finalisation merges the scenes in
scene_id order, so the final files do not depend on worker count or finishing order.
"""

from __future__ import annotations

import os
import shutil
import tarfile
from pathlib import Path

import pyarrow as pa
import webdataset as wds

from pipelines.sections import OutputSection
from pipelines.sweep import SceneResult
from schemas.failpoints import hit
from schemas.info import SCENES_FILE, SCORES_DIR, SCORES_FILE, SHARD_PATTERN, SHARDS_DIR, SPLITS, WORK_DIR
from schemas.samples import sample_blocks
from schemas.tables import SCENES, SCORES, read_table, write_table

SCORES_PART_ROWS = 500_000
SCENE_FIX = "delete its scene folder and rerun to redo the scene"
TAR_MTIME = 0.0  # fixed, so that equal content gives byte-identical shards


def scene_dir(version_dir: Path, scene_id: int) -> Path:
    return version_dir / WORK_DIR / f"scene-{scene_id:06d}"


def write_scene_result(version_dir: Path, result: SceneResult) -> Path:
    final = scene_dir(version_dir, result.scene["scene_id"])
    tmp = final.with_name(f".tmp-{final.name}-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    write_table(SCENES.from_rows([result.scene]), tmp / "scene.parquet", SCENES)
    write_table(SCORES.from_rows(result.scores), tmp / "scores.parquet", SCORES)
    hit("scene_write")
    with wds.TarWriter(str(tmp / "samples.tar"), mtime=TAR_MTIME) as sink:
        for sample in result.samples:
            sink.write(sample)
    if final.exists():  # a rerun of an already finished scene: keep the first copy
        shutil.rmtree(tmp)
    else:
        os.replace(tmp, final)
    return final


def finished_scenes(version_dir: Path) -> set[int]:
    work = version_dir / WORK_DIR
    if not work.is_dir():
        return set()
    return {int(p.name.split("-")[1]) for p in work.iterdir() if p.name.startswith("scene-") and (p / "samples.tar").is_file()}


def remove_stale_temporaries(version_dir: Path) -> None:
    """Temp files of a killed run (hidden `.name.tmp-PID` / `.tmp-*`): never under final names, removed here."""
    for folder in (version_dir, version_dir / SCORES_DIR, version_dir / SHARDS_DIR, version_dir / WORK_DIR):
        if folder.is_dir():
            for path in folder.glob(".*tmp-*"):
                shutil.rmtree(path) if path.is_dir() else path.unlink()


def finalize_tables(version_dir: Path, output: OutputSection, scene_ids: list[int]) -> list[Path]:
    """Merge per-scene outputs into the final tables and shards; returns the written files."""
    remove_stale_temporaries(version_dir)
    scene_tables = [read_table(scene_dir(version_dir, i) / "scene.parquet", SCENES) for i in scene_ids]
    scenes = pa.concat_tables(scene_tables).replace_schema_metadata(None)
    written = [write_table(scenes, version_dir / SCENES_FILE, SCENES)]
    splits = scenes.column("split").to_pylist()
    shards_dir = version_dir / SHARDS_DIR
    shards_dir.mkdir(exist_ok=True)
    (version_dir / SCORES_DIR).mkdir(exist_ok=True)
    for split in SPLITS:
        ids = [i for i, s in zip(scene_ids, splits) if s == split]
        if not ids:
            continue
        scores = pa.concat_tables([read_table(scene_dir(version_dir, i) / "scores.parquet", SCORES) for i in ids])
        scores = scores.replace_schema_metadata(None)
        for part, offset in enumerate(range(0, scores.num_rows, SCORES_PART_ROWS)):
            path = version_dir / SCORES_FILE.format(split=split, part=part)
            written.append(write_table(scores.slice(offset, SCORES_PART_ROWS), path, SCORES))
        shards = _write_shards(version_dir, split, ids, output)
        written.extend(shards)
    keep = set(written)
    for stale in list(shards_dir.glob("*.tar")) + list((version_dir / SCORES_DIR).glob("*.parquet")):
        if stale not in keep:
            stale.unlink()
    return written


def _write_shards(version_dir: Path, split: str, scene_ids: list[int], output: OutputSection) -> list[Path]:
    """The split's shards as byte copies of the scene tars' sample blocks, cut where webdataset's ShardWriter
    cuts (a new shard before a sample once `shard_max_count` samples or `shard_max_bytes` member bytes are
    in) and closed as tarfile closes: the same bytes as re-encoding every sample, without decoding them."""
    final_pattern = str(version_dir / SHARD_PATTERN.format(split=split))
    tmp_pattern = str(version_dir / SHARDS_DIR / f".tmp-{split}-%06d.tar")
    tmps: list[Path] = []
    sink = None
    count = size = 0
    try:
        for scene_id in scene_ids:
            path = scene_dir(version_dir, scene_id) / "samples.tar"
            blocks = sample_blocks(path, SCENE_FIX)
            with open(path, "rb") as source:
                for start, end, data_bytes in blocks:
                    if sink is None or count >= output.shard_max_count or size >= output.shard_max_bytes:
                        if sink is not None:
                            _close_tar(sink)
                        tmps.append(Path(tmp_pattern % len(tmps)))
                        sink = open(tmps[-1], "wb")
                        count = size = 0
                    source.seek(start)
                    sink.write(source.read(end - start))
                    count += 1
                    size += data_bytes
                    hit("shard_write")
    except BaseException:
        if sink is not None:
            sink.close()
        for tmp in tmps:
            tmp.unlink(missing_ok=True)
        raise
    if sink is not None:
        _close_tar(sink)
    paths = []
    for index, tmp in enumerate(tmps):
        final = Path(final_pattern % index)
        os.replace(tmp, final)
        paths.append(final)
    return paths


def _close_tar(sink) -> None:
    """End a tar as tarfile.close does: two zero blocks, then zeros up to a whole record."""
    sink.write(bytes(2 * tarfile.BLOCKSIZE))
    remainder = sink.tell() % tarfile.RECORDSIZE
    if remainder:
        sink.write(bytes(tarfile.RECORDSIZE - remainder))
    sink.close()
