"""One scene: draw it from its seed, place the occluders, sweep the camera grid, score every cell.

    from pipelines.sweep import plan_scenes, SceneWorker
    plans = plan_scenes(config)                           # deterministic, one seed per scene
    worker = SceneWorker(resolve(config), gallery, pools) # one per process (GL context, models)
    result = worker.run(plans[0])                         # SceneResult: scene row, score rows, samples

Every random draw of a scene comes from `numpy.random.default_rng(plan.seed)`; the
seed is stored in the scenes table, so any scene can be regenerated alone.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field

import numpy as np

from core.seeds import SCENE
from pipelines.assets.humans import Human
from pipelines.assets.splits import AssetPools
from pipelines.config import SweepConfig
from pipelines.face.backends import backend_for
from pipelines.face.cells import CellView, observe_cell
from pipelines.face.gallery import Gallery
from pipelines.face.observe import Observer
from pipelines.resolved import ResolvedConfig
from pipelines.sim.grid import camera_pose, cell_offsets
from pipelines.sim.render import Renderer
from pipelines.sim.staging import SceneStager, StagedScene
from schemas.info import SPLITS
from schemas.samples import DEPTH, FACE, META, sample_key
from schemas.tables import SCORES


@dataclass(frozen=True)
class ScenePlan:
    scene_id: int
    split: str
    seed: int


@dataclass
class SceneResult:
    scene: dict
    scores: list[dict]
    samples: list[dict]
    timings: dict[str, float] = field(default_factory=dict)


def scene_seed(dataset_seed: int, scene_id: int) -> int:
    """A 63-bit seed per scene, derived from the dataset seed (stream 2) and the scene id."""
    state = np.random.SeedSequence([dataset_seed, SCENE, scene_id]).generate_state(2, np.uint32)
    return int((int(state[0]) << 31) ^ int(state[1])) & (2**63 - 1)


def plan_scenes(config: SweepConfig) -> list[ScenePlan]:
    counts = {"train": config.splits.train_scenes, "val": config.splits.val_scenes, "test": config.splits.test_scenes}
    plans, scene_id = [], 0
    for split in SPLITS:
        for _ in range(counts[split]):
            plans.append(ScenePlan(scene_id, split, scene_seed(config.dataset.seed, scene_id)))
            scene_id += 1
    return plans


def camera_rig(resolved: ResolvedConfig, pools: AssetPools) -> tuple[SceneStager, Observer]:
    """(stager, observer) over one GL context and one set of face models: what the sweep, the live episodes
    and the env each hold once per process."""
    config = resolved.config
    stager = SceneStager(resolved.stage_settings(), pools, resolved.objects(), Renderer(config.camera.width, config.camera.height))
    return stager, Observer(stager.renderer, backend_for(config.face, config.engine.device), config.camera, config.face)


class SceneWorker:
    """Holds one GL context, the face models and the gallery; runs scenes one after another."""

    def __init__(self, resolved: ResolvedConfig, gallery: Gallery, pools: AssetPools):
        self.config = resolved.config
        self.gallery = gallery
        self.stager, self.observer = camera_rig(resolved, pools)
        self.scenario = self.stager.scenario
        self.renderer = self.stager.renderer

    def stage(self, seed: int, split: str) -> StagedScene:
        return self.stager.stage(seed, split, cull=self.config.camera.cull)  # the sweep's cameras stay on its grid

    def run(self, plan: ScenePlan) -> SceneResult:
        config = self.config
        timings: dict[str, float] = {}
        start = time.perf_counter()
        staged = self.stage(plan.seed, plan.split)
        human, scene, placed, center_occlusion = staged.human, staged.scene, staged.placed, staged.center_occlusion
        human_id = human.human_id
        timings["build"] = time.perf_counter() - start
        scene_row = {
            "scene_id": plan.scene_id, "split": plan.split, "scenario": self.scenario.name,
            "human_id": human_id, "identity": self.gallery.identity[human_id],
            "occluders": [{"object_id": p.occluder.object_id, "position": [float(v) for v in p.position],
                           "quaternion": [float(v) for v in p.quaternion], "scale": float(p.scale)} for p in placed],
            "human_position": [0.0, 0.0, 0.0], "human_yaw_deg": human.yaw_deg,
            "face_center": [float(v) for v in human.face_center],
            "target_occlusion": staged.target_occlusion,
            "center_occlusion": center_occlusion,
            "grid_cols": config.grid.cols, "grid_rows": config.grid.rows,
            "grid_spacing": config.grid.spacing, "grid_distance": config.grid.distance, "seed": plan.seed,
        }
        scores, samples = self.sweep(plan, scene, human, timings)
        return SceneResult(scene_row, scores, samples, timings)

    def sweep(self, plan: ScenePlan, scene, human: Human, timings: dict[str, float]) -> tuple[list[dict], list[dict]]:
        """Look from every cell; the detected faces are embedded together at the end (one batched network pass)."""
        config, backend = self.config, self.observer.backend
        offsets_h, offsets_v = cell_offsets(config.grid.cols, config.grid.rows, config.grid.spacing)
        cells = []
        for gy, off_v in enumerate(offsets_v):
            for gx, off_h in enumerate(offsets_h):
                position, forward = camera_pose(human.face_center, config.grid.distance, config.grid.aim, off_h, off_v)
                scene.set_camera(position, forward)
                cell = observe_cell(self.observer, scene, human, config.face, embed=False, projected=config.face.undetected_crops)
                for name, seconds in cell.view.timings.items():
                    timings[name] = timings.get(name, 0.0) + seconds
                cells.append((gx, gy, position, off_h, off_v, cell))
        start = time.perf_counter()
        chips = [cell.chip for *_, cell in cells if cell.chip is not None]
        vectors = iter(backend.embed_chips(np.stack(chips)) if chips else [])
        timings["embed"] = timings.get("embed", 0.0) + time.perf_counter() - start
        scores, samples = [], []
        for gx, gy, position, off_h, off_v, cell in cells:
            if cell.detected:
                cell.embedded(next(vectors)).matched(self.gallery, human.human_id)
            row = self.score_row(plan.scene_id, gx, gy, position, off_h, off_v, cell)
            scores.append(row)
            if cell.crops is not None:  # every detected cell; undetected ones too with face.undetected_crops
                jpg, png = cell.crops
                samples.append({"__key__": row["key"], FACE: jpg, DEPTH: png,
                                META: json.dumps(row, sort_keys=True, allow_nan=False).encode()})
        return scores, samples

    def score_row(self, scene_id: int, gx: int, gy: int, position, off_h: float, off_v: float, cell: CellView) -> dict:
        """The cell's score row, with exactly the columns of schemas.tables.SCORES (null where undetected);
        `key` names its sample (every detected cell; undetected ones with a stored crop)."""
        view = cell.view
        row = dict.fromkeys(SCORES.names)
        row.update({
            "scene_id": scene_id, "gx": gx, "gy": gy,
            "cam_x": float(position[0]), "cam_y": float(position[1]), "cam_z": float(position[2]),
            "offset_h": float(off_h), "offset_v": float(off_v),
            "detected": view.embedding is not None,
            "occlusion": float(view.occlusion), "face_pixels": int(view.face_pixels),
            "key": sample_key(scene_id, gy, gx) if cell.crops is not None else None,
        })
        if cell.match is not None:
            match = cell.match
            row.update(cell.pipeline_outputs())
            row.update({"nearest_id": match.nearest_id, "true_distance": match.true_distance, "true_score": match.true_score,
                        "correct": match.correct})
        return {k: _f32(v) if isinstance(v, float) else v for k, v in row.items()}

    def close(self) -> None:
        self.renderer.close()


def _f32(value: float) -> float:
    """Round through float32 so that the JSON in a shard equals the Parquet value."""
    return float(np.float32(value)) if math.isfinite(value) else value
