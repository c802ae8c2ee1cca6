"""Scene staging: draw a scene from its seed (human, occluders, placement) and bind it to a renderer.

    from pipelines.sim.staging import SceneStager
    stager = SceneStager(resolved.stage_settings(), pools, resolved.objects(), Renderer(640, 480))
    staged = stager.stage(seed, "val")      # StagedScene: human, scene (camera at the grid centre), placements
    staged.scene.set_camera(position)

What the sweep and the closed-loop evaluator share. Every random draw comes from
`numpy.random.default_rng(seed)`; `staged.rng` continues that generator after the
scene's own draws (the evaluator draws its random start from it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipelines.assets.humans import Human, HumanPack, as_occluder
from pipelines.assets.occluder import Occluder
from pipelines.assets.scenarios import OBJECT_SOURCES, ScenarioPack
from pipelines.assets.splits import AssetPools
from pipelines.sections import CameraSection, GridSection, SceneSection
from pipelines.sim.culling import ViewRegion, cull_outside
from pipelines.sim.grid import camera_position
from pipelines.sim.placement import draw_placements, place_occluders
from pipelines.sim.render import Renderer
from pipelines.sim.scene import GROUP_HUMAN, Scene, build_scene


@dataclass(frozen=True)
class StageSettings:
    """What staging reads of a sweep's config (`pipelines.resolved.ResolvedConfig.stage_settings()` builds it)."""

    scenario: ScenarioPack
    humans: HumanPack  # a pack, or generated identities already made
    grid: GridSection
    camera: CameraSection
    scene: SceneSection


@dataclass
class StagedScene:
    human: Human
    scene: Scene  # bound to the stager's renderer
    placed: list
    target_occlusion: float
    center_occlusion: float
    rng: np.random.Generator  # the scene's generator, after the scene's own draws
    triangles: tuple[int, int] | None = None  # the human's (drawn, total) triangles when culled to the grid's view


class SceneStager:
    """Holds the human pack, the occluders and a renderer; stages scenes one after another."""

    def __init__(self, settings: StageSettings, pools: AssetPools, objects: dict[str, Occluder], renderer: Renderer):
        self.settings = settings
        self.scenario = settings.scenario
        self.pools = pools
        self.objects = objects
        self.pack = settings.humans
        self.renderer = renderer

    def stage(self, seed: int, split: str, cull: bool = False) -> "StagedScene":
        """Draw a scene from `seed` (human, occluders, placement) and bind it to the renderer.

        With `cull`, the human's triangles that no cell of the grid can see in its render window are not
        drawn (pipelines/sim/culling.py): for the sweep, whose cameras stay on the grid."""
        config, pack = self.settings, self.scenario
        rng = np.random.default_rng(seed)
        humans, object_ids = self.pools.for_split(split)
        human_id = int(humans[rng.integers(len(humans))])
        human = self.pack.load(human_id)
        if OBJECT_SOURCES[pack.source].other_people:  # another person of the split, of another identity
            others = [h for h in humans if self.pools.identity[h] != self.pools.identity[human_id]]
            picks = rng.choice(len(others), size=min(pack.occluders, len(others)), replace=False)
            occluders = [as_occluder(self.pack.load(int(others[i]))) for i in sorted(picks)]
        else:
            picks = rng.choice(len(object_ids), size=min(pack.occluders, len(object_ids)), replace=False)
            occluders = [self.objects[object_ids[i]] for i in sorted(picks)]
        drawn = draw_placements(occluders, human, pack, config.scene.scale_jitter, rng)
        scene = build_scene(human, [d.placement for d in drawn], config.camera)
        region = ViewRegion.for_grid(human.face_center, human.face_height, config.grid, config.camera) if cull else None
        triangles = cull_outside(scene, region, (GROUP_HUMAN,)) if region is not None else None
        self.renderer.bind(scene)
        center = camera_position(human.face_center, config.grid.distance, 0.0, 0.0)
        # Placement measures occlusion on the full frame whatever camera.window says: its bisection
        # would otherwise turn 1e-4 rasteriser differences into other object positions (~2 % of a sweep).
        self.renderer.set_window(None)
        placed = place_occluders(scene, self.renderer, drawn, human, center, config.scene.placement_steps)
        scene.set_camera(center)
        center_occlusion, _ = self.renderer.face_occlusion()
        return StagedScene(human, scene, placed, float(drawn[0].target) if drawn else 0.0, center_occlusion, rng, triangles)
