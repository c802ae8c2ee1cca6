"""Build a versioned dataset: resolve inputs, sweep every scene, finalise atomically.

    from pipelines.config import load_config
    from pipelines.dataset import build_dataset
    path = build_dataset(load_config("configs/smoke.toml"))   # data/smoke/v1.0.0-<hash8>

The version id hashes (config recipe, human pack, occluder pool, face models,
codebase_version): the same inputs give the same id. Until `info.json` is written the
folder holds `.in_progress.json` and readers refuse it; rerunning resumes it.
"""

from __future__ import annotations

import datetime as dt
import fcntl
import hashlib
import json
import os
import shutil
import subprocess
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
from tqdm import tqdm

from core.engines import start_workers
from core.files import json_text, sha256_file, write_text_atomic
from pipelines.assets.humans import HumanPack
from pipelines.assets.pool import load_pool, pool_hash
from pipelines.assets.scenarios import OBJECT_SOURCES
from pipelines.assets.splits import split_assets
from pipelines.config import SweepConfig
from pipelines.engine import RunStats, WorkerContext, run_scenes
from pipelines.face.backends import backend_for, model_hashes
from pipelines.face.gallery import duplicate_check, render_gallery
from pipelines.quality import format_report, realism_report
from pipelines.resolved import ResolvedConfig, gallery_settings, objects_dir, output_root, resolve
from pipelines.sim.grid import cell_offsets
from pipelines.sweep import SceneWorker, plan_scenes
from pipelines.writers import finalize_tables, finished_scenes
from schemas.failpoints import hit
from schemas.info import (
    CODEBASE_VERSION,
    IN_PROGRESS_FILE,
    INFO_FILE,
    SCENES_FILE,
    SCORES_DIR,
    WORK_DIR,
    AssetsInfo,
    CountsInfo,
    DatasetError,
    DatasetInfo,
    FaceBackendInfo,
    FileEntry,
    GridInfo,
    HumansInfo,
    ObjectsInfo,
    QualityInfo,
    ScenarioInfo,
    SplitsInfo,
    open_version,
)
from schemas.samples import sample_count
from schemas.tables import SCENES, SCORES, read_table


@dataclass(frozen=True)
class Inputs:
    resolved: ResolvedConfig  # the config with its scenario pack and humans read: what the workers are built from
    objects_dir: Path
    objects_hash: str
    object_ids: list[str]
    object_sources: dict
    object_items: list[dict]
    version_id: str

    @property
    def pack(self) -> HumanPack:
        return self.resolved.humans

    @property
    def hashes(self) -> dict:
        return {"humans": self.pack.pack_hash, "objects": self.objects_hash, "face_models": model_hashes()}


def resolve_inputs(config: SweepConfig, progress: bool = False) -> Inputs:
    """Check every input exists before anything renders (generated humans are made here); derive the version id."""
    with tqdm(total=config.humans.count, unit="human", desc="humans", disable=not (progress and config.generated_humans())) as bar:
        resolved = resolve(config, bar)
    pack = resolved.humans
    source = OBJECT_SOURCES[resolved.scenario.source]
    pool_dir = objects_dir(config)
    sources: dict = {}
    if source.catalogued:
        load_pool(pool_dir)  # a clear error (run `make assets`) before anything else
        catalog = json.loads((pool_dir / "catalog.json").read_text())
        items = [{k: entry[k] for k in ("object_id", "kind", "source", "license", "size_m")} for entry in catalog["objects"]]
        objects_hash, sources = pool_hash(pool_dir), catalog.get("sources", {})
    else:  # generated from the recipe (urban) or drawn from the human pack (humans)
        items = [{"object_id": o.object_id, "kind": o.kind, "source": o.source, "license": o.license, "size_m": o.size_m}
                 for o in resolved.objects().values()]
        objects_hash = hashlib.sha256(json.dumps(items, sort_keys=True).encode()).hexdigest()
    recipe = {"recipe": resolved.recipe(), "humans": pack.pack_hash, "objects": objects_hash,
              "face_models": model_hashes(), "codebase_version": CODEBASE_VERSION}
    digest = hashlib.sha256(json.dumps(recipe, sort_keys=True).encode()).hexdigest()
    return Inputs(resolved, pool_dir, objects_hash, sorted(i["object_id"] for i in items), sources,
                  items, f"v{config.dataset.version}-{digest[:8]}")


def local_worker(config: SweepConfig) -> SceneWorker:
    """A sweep's scene worker in this process, with the gallery and asset split the sweep of `config` uses (benchmarks)."""
    inputs = resolve_inputs(config)
    gallery = render_gallery(inputs.pack, gallery_settings(config))
    pools = split_assets(gallery.identity, inputs.object_ids, config.splits, config.dataset.seed)
    return SceneWorker(inputs.resolved, gallery, pools)


def code_version() -> str:
    try:
        out = subprocess.run(["git", "describe", "--always", "--dirty"], cwd=Path(__file__).parent, capture_output=True, text=True, timeout=10)
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def update_latest(version_dir: Path) -> None:
    link = version_dir.parent / "latest"
    tmp = version_dir.parent / f".latest-{os.getpid()}"
    tmp.unlink(missing_ok=True)
    tmp.symlink_to(version_dir.name)
    os.replace(tmp, link)


def build_dataset(config: SweepConfig, progress: bool = True, log=print) -> Path:
    phases = Phases()
    inputs = resolve_inputs(config, progress)
    phases.done("inputs")
    version_dir = output_root(config) / config.dataset.name / inputs.version_id
    if (version_dir / INFO_FILE).is_file() and not (version_dir / IN_PROGRESS_FILE).exists():
        open_version(version_dir)  # validates info.json
        log(f"dataset version already complete: {version_dir}")
        update_latest(version_dir)
        return version_dir
    if config.engine.kind == "local" and config.engine.workers > 1:
        start_workers("pipelines.engine")  # the workers' imports run beside the gallery
    backend = backend_for(config.face)  # also describes itself in info.json
    with tqdm(total=len(inputs.pack.ids), unit="human", desc="gallery", disable=not progress) as bar:
        gallery = render_gallery(inputs.pack, gallery_settings(config), bar, backend, _gallery_workers(config))
    phases.done("gallery")

    # every input has been read (a bad human pack fails above), so the version folder starts here
    fresh = not version_dir.exists()
    version_dir.mkdir(parents=True, exist_ok=True)
    with sweep_lock(version_dir):
        try:
            return _sweep(config, inputs, version_dir, gallery, backend, progress, log, phases)
        except BaseException:
            if fresh and not finished_scenes(version_dir):  # a sweep refused or stopped before its first scene leaves nothing
                shutil.rmtree(version_dir, ignore_errors=True)
            raise


@contextmanager
def sweep_lock(version_dir: Path) -> Iterator[None]:
    """One sweep per version folder: a second one into the same --out is refused, not interleaved."""
    fd = os.open(version_dir, os.O_RDONLY)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError as exc:
            raise DatasetError(f"{version_dir}: another sweep is writing this version right now; wait for it to finish "
                               "(its last line names the version) or stop it, then rerun") from exc
        yield
    finally:
        os.close(fd)  # closing the descriptor releases the lock


class Phases:
    """Wall time of a build's phases, for one closing line that says where the time went."""

    def __init__(self):
        self.start = self.last = time.perf_counter()
        self.seconds: dict[str, float] = {}

    def done(self, name: str) -> None:
        now = time.perf_counter()
        self.seconds[name] = self.seconds.get(name, 0.0) + now - self.last
        self.last = now

    def line(self, startup: float) -> str:
        parts = [f"{name} {seconds:.1f} s" for name, seconds in self.seconds.items()]
        return f"time: {', '.join(parts)} (workers ready after {startup:.1f} s); {time.perf_counter() - self.start:.1f} s in all"


def _sweep(config: SweepConfig, inputs: Inputs, version_dir: Path, gallery, backend, progress: bool, log, phases: Phases) -> Path:
    marker = version_dir / IN_PROGRESS_FILE
    if not marker.exists():
        write_text_atomic(marker, json_text({"config": config.to_dict(), "started_at": _now()}, sort_keys=True))
    pools = split_assets(gallery.identity, inputs.object_ids, config.splits, config.dataset.seed)
    plans = plan_scenes(config)
    done = finished_scenes(version_dir)
    todo = [p for p in plans if p.scene_id not in done]
    if done:
        log(f"resuming {version_dir.name}: {len(done)} of {len(plans)} scenes already done")
    stats = run_scenes(todo, WorkerContext(inputs.resolved, gallery, pools), version_dir, config.engine.workers, progress,
                      len(plans) - len(todo), engine=config.engine.kind)
    phases.done("sweep")

    files = finalize_tables(version_dir, config.output, [p.scene_id for p in plans])
    hit("finalize")
    scenes = read_table(version_dir / SCENES_FILE, SCENES)
    scores = pa.concat_tables([read_table(p, SCORES) for p in sorted((version_dir / SCORES_DIR).glob("*.parquet"))])
    quality = realism_report(scores, scenes)
    info = DatasetInfo(
        codebase_version=CODEBASE_VERSION, name=config.dataset.name, version=inputs.version_id,
        config=config.to_dict(), seed=config.dataset.seed,
        assets=AssetsInfo(
            humans=HumansInfo(path=str(inputs.pack.root), hash=inputs.pack.pack_hash, count=len(inputs.pack.ids), source=inputs.pack.source,
                              license=inputs.pack.license, publishable=inputs.pack.publishable, skipped=list(gallery.skipped)),
            objects=ObjectsInfo(path=str(inputs.objects_dir), hash=inputs.objects_hash, count=len(inputs.object_ids),
                                sources=inputs.object_sources, items=inputs.object_items),
        ),
        face_backend=FaceBackendInfo(**backend.describe()),
        grid=_grid_info(config),
        splits=SplitsInfo(**pools.to_dict(), disjoint=pools.check(), duplicates=duplicate_check(gallery, config.splits.duplicate_distance)),
        counts=_counts(scenes, scores, files),
        quality=QualityInfo.from_dict(quality, "the realism report"),
        files=[_file_entry(version_dir, p) for p in files],
        created_at=_now(), code_version=code_version(),
        extra={"last_run": _run_summary(stats)},
        scenario=ScenarioInfo(name=inputs.resolved.scenario.name, hash=inputs.resolved.scenario.hash, pack=inputs.resolved.scenario.to_dict()),
    )
    write_text_atomic(version_dir / INFO_FILE, info.to_json())
    hit("info_written")
    marker.unlink()
    shutil.rmtree(version_dir / WORK_DIR, ignore_errors=True)
    update_latest(version_dir)
    phases.done("tables")
    log(format_report(quality))
    log(phases.line(stats.startup_seconds))
    return version_dir


def _gallery_workers(config: SweepConfig) -> int:
    """The sweep's local workers render the missing gallery too (Ray sweeps keep it in this process)."""
    return config.engine.workers if config.engine.kind == "local" else 1


def _grid_info(config: SweepConfig) -> GridInfo:
    h, v = cell_offsets(config.grid.cols, config.grid.rows, config.grid.spacing)
    return GridInfo(cols=config.grid.cols, rows=config.grid.rows, spacing=config.grid.spacing, distance=config.grid.distance,
                    aim=config.grid.aim, offset_h=[round(float(x), 6) for x in h], offset_v=[round(float(x), 6) for x in v],
                    axes="gx grows to the drone's right (world +y), gy grows upward (world +z); the drone looks along -x")


def _counts(scenes: pa.Table, scores: pa.Table, files: list[Path]) -> CountsInfo:
    splits = scenes.column("split").to_pylist()
    return CountsInfo(scenes=scenes.num_rows, cells=scores.num_rows, detected=int(pc.sum(scores.column("detected")).as_py() or 0),
                      shards=sum(1 for p in files if p.suffix == ".tar"),
                      scenes_by_split={split: splits.count(split) for split in sorted(set(splits))})


def _file_entry(version_dir: Path, path: Path) -> FileEntry:
    return FileEntry(str(path.relative_to(version_dir)), sha256_file(path), path.stat().st_size,
                     rows=pq.ParquetFile(path).metadata.num_rows if path.suffix == ".parquet" else None,
                     samples=sample_count(path) if path.suffix == ".tar" else None)


def _run_summary(stats: RunStats) -> dict:
    return {"scenes": stats.scenes, "cells": stats.cells, "seconds": round(stats.seconds, 2),
            "worker_startup_seconds": round(stats.startup_seconds, 2),
            "cells_per_second": round(stats.cells / stats.seconds, 3) if stats.seconds else None,
            "seconds_by_stage": {k: round(v, 2) for k, v in sorted(stats.timings.items())}}


def _now() -> str:
    return dt.datetime.now(dt.timezone.utc).replace(microsecond=0).isoformat()

