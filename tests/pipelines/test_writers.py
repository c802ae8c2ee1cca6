"""Per-scene work outputs and finalisation: shard round trips through webdataset itself."""

import json

import pyarrow.parquet as pq
import pytest
import webdataset as wds

from pipelines.config import load_config
from pipelines.sweep import SceneResult
from pipelines.writers import finalize_tables, finished_scenes, scene_dir, write_scene_result
from schemas.samples import ShardError, read_samples, sample_key
from tests.schemas.test_tables import scene_row, score_row, undetected_row


def fake_result(scene_id, split, detected=(0, 1)):
    rows, samples = [], []
    for gx in range(3):
        if gx in detected:
            key = sample_key(scene_id, 0, gx)
            row = score_row(scene_id=scene_id, gx=gx, gy=0, key=key)
            samples.append({"__key__": key, "face.jpg": b"jpg%d" % gx, "depth.png": b"png", "json": json.dumps(row).encode()})
        else:
            row = undetected_row(scene_id=scene_id, gx=gx, gy=0)
        rows.append(row)
    return SceneResult(scene_row(scene_id=scene_id, split=split), rows, samples)


def test_scene_outputs_are_atomic_and_first_copy_wins(tmp_path):
    write_scene_result(tmp_path, fake_result(0, "train"))
    assert finished_scenes(tmp_path) == {0}
    first = (scene_dir(tmp_path, 0) / "scores.parquet").read_bytes()
    write_scene_result(tmp_path, fake_result(0, "train", detected=()))
    assert (scene_dir(tmp_path, 0) / "scores.parquet").read_bytes() == first
    assert [p.name for p in (tmp_path / ".work").iterdir()] == ["scene-000000"]  # no temp folders left


def test_finalize_splits_shards_and_round_trips_through_webdataset(tmp_path):
    config = load_config(None, ["output.shard_max_count=3"])
    for scene_id, split in [(0, "train"), (1, "train"), (2, "val")]:
        write_scene_result(tmp_path, fake_result(scene_id, split, detected=(0, 1) if split == "train" else ()))
    files = finalize_tables(tmp_path, config.output, [0, 1, 2])
    names = sorted(str(p.relative_to(tmp_path)) for p in files)
    # 4 train samples at 3 per shard -> 2 shards; val has no detection -> scores but no shard
    assert names == ["scenes.parquet", "scores/train-00000.parquet", "scores/val-00000.parquet",
                     "shards/train-000000.tar", "shards/train-000001.tar"]
    dataset = wds.WebDataset([str(tmp_path / "shards" / f"train-00000{i}.tar") for i in range(2)], shardshuffle=False)
    keys = [sample["__key__"] for sample in dataset]
    assert keys == ["s000000_y00_x00", "s000000_y00_x01", "s000001_y00_x00", "s000001_y00_x01"]
    assert pq.read_table(tmp_path / "scores/train-00000.parquet").num_rows == 6
    assert not list((tmp_path / "shards").glob(".tmp-*"))


def test_finalize_is_repeatable_byte_for_byte(tmp_path):
    config = load_config(None)
    for scene_id in range(2):
        write_scene_result(tmp_path, fake_result(scene_id, "train"))
    first = {p: p.read_bytes() for p in finalize_tables(tmp_path, config.output, [0, 1])}
    second = {p: p.read_bytes() for p in finalize_tables(tmp_path, config.output, [0, 1])}
    assert first == second


def test_corrupt_sample_tar_is_named(tmp_path):
    write_scene_result(tmp_path, fake_result(0, "train"))
    tar = scene_dir(tmp_path, 0) / "samples.tar"
    tar.write_bytes(b"not a tar at all" * 40)
    with pytest.raises(ShardError, match="samples.tar: corrupt"):
        read_samples(tar)


@pytest.mark.parametrize("cut", [["output.shard_max_count=4"], ["output.shard_max_bytes=1000000"]])
def test_shards_are_the_bytes_webdataset_s_shard_writer_writes(tmp_path, cut):
    import random

    from pipelines.writers import TAR_MTIME

    rng = random.Random(7)
    config = load_config(None, cut)
    results = []
    for scene_id in range(4):
        result = fake_result(scene_id, "train", detected=(0, 1, 2))
        for sample in result.samples:  # sizes around block edges: 0, 511, 512, 513, ...
            sample["face.jpg"] = rng.randbytes(rng.choice([0, 511, 512, 513, 400_000, 400_000]))
        write_scene_result(tmp_path, result)
        results.append(result)
    files = [p for p in finalize_tables(tmp_path, config.output, [0, 1, 2, 3]) if p.suffix == ".tar"]
    assert len(files) >= 2
    expected = tmp_path / "expected"
    expected.mkdir()
    with wds.ShardWriter(str(expected / "%06d.tar"), maxcount=config.output.shard_max_count,
                         maxsize=config.output.shard_max_bytes, verbose=0, mtime=TAR_MTIME) as sink:
        for result in results:
            for sample in result.samples:
                sink.write(sample)
    assert [p.read_bytes() for p in files] == [p.read_bytes() for p in sorted(expected.iterdir())]


def test_finalize_names_a_corrupt_scene_tar_and_keeps_no_partial_shard(tmp_path):
    config = load_config(None)
    for scene_id in range(2):
        write_scene_result(tmp_path, fake_result(scene_id, "train"))
    tar = scene_dir(tmp_path, 1) / "samples.tar"
    tar.write_bytes(tar.read_bytes()[:700])
    with pytest.raises(ShardError, match="scene-000001/samples.tar: corrupt"):
        finalize_tables(tmp_path, config.output, [0, 1])
    assert not list((tmp_path / "shards").glob("*.tar"))
