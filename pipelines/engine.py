"""Engines that run scenes: `local` = a process pool, `ray` = Ray actors; one GL context per worker.

    stats = run_scenes(plans, context, version_dir, workers=2)

Workers are forked from a clean server process (core.engines), so no GL or dlib state is
inherited; each builds its renderer, face models and occluder meshes once, then writes every
finished scene itself (atomically), so a killed sweep loses at most the scenes in flight.
`RunStats.startup_seconds` is how long the last worker took to be ready.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from core.engines import ENGINES
from pipelines.assets.splits import AssetPools
from pipelines.face.gallery import Gallery
from pipelines.resolved import ResolvedConfig
from pipelines.sweep import ScenePlan, SceneWorker
from pipelines.writers import write_scene_result


@dataclass(frozen=True)
class WorkerContext:
    resolved: ResolvedConfig
    gallery: Gallery
    pools: AssetPools


@dataclass
class RunStats:
    scenes: int = 0
    cells: int = 0
    detected: int = 0
    seconds: float = 0.0  # wall time of the run, worker start-up included
    first_start: float = float("inf")  # wall clock (time.time) when the first scene started
    last_end: float = 0.0
    started_at: float = 0.0  # wall clock when the run began (before any worker started)
    ready_at: dict[int, float] = field(default_factory=dict)  # worker pid -> wall clock when it was ready
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def startup_seconds(self) -> float:
        """From the run's start until its last worker was ready for scenes (imports, GL context, models)."""
        return max(self.ready_at.values()) - self.started_at if self.ready_at else 0.0

    @property
    def sweep_seconds(self) -> float:
        """Wall time from the first scene's start to the last scene's end (start-up excluded)."""
        return max(self.last_end - self.first_start, 0.0)

    def add(self, cells: int, detected: int, timings: dict[str, float], span: tuple[float, float], ready: tuple[int, float]) -> None:
        self.ready_at[ready[0]] = ready[1]
        self.first_start = min(self.first_start, span[0])
        self.last_end = max(self.last_end, span[1])
        self.scenes += 1
        self.cells += cells
        self.detected += detected
        for name, seconds in timings.items():
            self.timings[name] = self.timings.get(name, 0.0) + seconds


_WORKER: SceneWorker | None = None
_VERSION_DIR: Path | None = None
_READY: tuple[int, float] = (0, 0.0)  # this worker's pid and the wall clock when it was ready


def _init_worker(context: WorkerContext, version_dir: Path) -> None:
    import cv2
    import torch

    torch.set_num_threads(1)  # the embedding network: one thread per worker, workers fill the cores
    cv2.setNumThreads(1)  # likewise OpenCV's resizes and codecs: its pool threads would compete with the other workers
    global _WORKER, _VERSION_DIR, _READY
    _WORKER = SceneWorker(context.resolved, context.gallery, context.pools)
    _VERSION_DIR = version_dir
    _READY = (os.getpid(), time.time())


def _run_scene(plan: ScenePlan) -> tuple[int, int, int, dict[str, float], tuple[float, float], tuple[int, float]]:
    started_at = time.time()
    start = time.perf_counter()
    result = _WORKER.run(plan)
    write_start = time.perf_counter()
    write_scene_result(_VERSION_DIR, result)
    timings = dict(result.timings)
    timings["write"] = time.perf_counter() - write_start
    timings["total"] = time.perf_counter() - start
    detected = sum(1 for row in result.scores if row["detected"])
    return plan.scene_id, len(result.scores), detected, timings, (started_at, time.time()), _READY


def run_scenes(plans: list[ScenePlan], context: WorkerContext, version_dir: Path, workers: int,
              progress: bool = True, already_done: int = 0, engine: str = "local") -> RunStats:
    """Run the plans on `engine` ("local": a process pool; "ray": Ray actors), each scene written by its worker."""
    stats = RunStats()
    if not plans:
        return stats
    bar = tqdm(total=len(plans) + already_done, initial=already_done, unit="scene", desc="sweep", disable=not progress, dynamic_ncols=True)
    start = time.perf_counter()
    stats.started_at = time.time()

    def record(outcome: tuple) -> None:
        _, cells, detected, timings, span, ready = outcome
        stats.add(cells, detected, timings, span, ready)
        elapsed = time.perf_counter() - start
        bar.set_postfix(cells_per_s=f"{stats.cells / elapsed:.2f}", detected=f"{stats.detected}/{stats.cells}")
        bar.update(1)

    try:
        if engine == "local" and workers == 1:  # in this process: no pool to start
            _init_worker(context, version_dir)
            outcomes = map(_run_scene, plans)
        else:
            outcomes = ENGINES[engine](_init_worker, (context, version_dir), _run_scene, plans, workers)
        for outcome in outcomes:
            record(outcome)
    finally:
        bar.close()
        global _WORKER
        if _WORKER is not None:
            _WORKER.close()
            _WORKER = None
    stats.seconds = time.perf_counter() - start
    return stats
