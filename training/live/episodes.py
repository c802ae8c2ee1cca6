"""Closed-loop episodes in the live simulator: every policy flies the same scenes from the same start.

    worker = EpisodeWorker(setup)                 # one GL context, face models, gallery, policies
    rows = worker.run(EpisodePlan(0, seed))       # one row per (policy, step)

Each step renders the current view, detects and scores the face with the dataset's
backend, hands the crop to the policy and applies its move (one grid step per axis at
most). A lost face scores 0 and is flagged; the episode goes on. Views are cached per
episode on the integer lattice of moves, so the oracle's look-ahead costs little.

Starts `center` and `random` redraw the placement (a new scene seed drawn from the
episode's) until the start view shows a detected face, at most `max_redraws` times;
the redraws are counted in the table. Start `any` is the centre without redraws.
With `media_episodes`, the first episodes also write each policy's camera video, crop filmstrip
and a side-by-side figure (training/media); the others render nothing more.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from core.seeds import EPISODE, POLICY, REDRAW
from pipelines.assets.scenarios import load_scenario
from pipelines.assets.splits import AssetPools, split_assets
from pipelines.config import SweepConfig, config_from_dict
from pipelines.face.cells import observe_cell
from pipelines.face.gallery import Gallery, render_gallery
from pipelines.resolved import ResolvedConfig, gallery_settings, resolve, version_scenario
from pipelines.sim.grid import camera_pose, cell_offsets
from pipelines.sweep import camera_rig
from training.live.policies import make_policy
from training.media.episodes import EpisodeMedia, episode_folder
from training.policies.moves import MOVES, Context
from training.trial.cache import feature_vector


@dataclass(frozen=True)
class EpisodeSetup:
    resolved: ResolvedConfig  # the dataset's config with the evaluation scenario, read once (val_world)
    gallery: Gallery
    pools: AssetPools  # episodes draw from the "val" pools only
    policies: tuple[str, ...]
    steps: int
    step_size: float
    start: str  # one of training.live.settings.START_MODES (start_offset)
    checkpoint: str | None
    soft: bool
    none_threshold: float
    max_redraws: int = 20
    projected_crops: bool = False  # undetected views also get crops where the face projects (row['projected'])
    media_episodes: int = 0  # the first this many episodes also write media (training/media) ...
    media_dir: str | None = None  # ... into this folder
    rerun_episodes: int = 0  # the first this many episodes are also logged to a Rerun recording (training/media/recording) ...
    rerun_dir: str | None = None  # ... one part per episode in this folder ...
    rerun_id: str = ""  # ... all of one recording

    @property
    def config(self) -> SweepConfig:
        return self.resolved.config


@dataclass(frozen=True)
class LiveView:
    """One live view of an episode: what the table records, what a policy and the env see."""

    offset_h: float
    offset_v: float
    position: tuple[float, float, float]
    occlusion: float
    detected: bool
    score: float  # 0 without a detection
    true_score: float
    correct: bool
    crops: tuple[bytes, bytes] | None  # face.jpg, depth.png of a detected face
    projected: tuple[bytes, bytes] | None = None  # undetected: the crops at the projected face box (when asked for)
    features: np.ndarray | None = None  # the face pipeline's outputs (training.trial.cache.FEATURES), as in the scores table
    window: tuple[bytes, tuple[int, int], tuple[int, int]] | None = None  # recorded episodes: the rendered window (JPEG, origin, size)

    def table_row(self) -> dict:
        """The view's columns of schemas.tables.EPISODES."""
        return {"offset_h": self.offset_h, "offset_v": self.offset_v, "cam_x": self.position[0], "cam_y": self.position[1],
                "cam_z": self.position[2], "occlusion": self.occlusion, "detected": self.detected, "score": self.score,
                "true_score": self.true_score, "correct": self.correct}


@dataclass(frozen=True)
class EpisodePlan:
    episode: int
    seed: int


def val_world(info, scenario: str | None = None) -> tuple[ResolvedConfig, Gallery, AssetPools]:
    """(resolved config, gallery, pools) that episodes of a dataset version fly in: its config (with `scenario`, a
    pack name or file, instead of its own) read once, its gallery, and its held-out humans and objects."""
    own = version_scenario(info)  # the version's copy of its pack (None before 1.1: its scene.scenario file is read)
    if scenario is None:
        world = resolve(config_from_dict(info.config), scenario=own)
    else:
        world = resolve(config_from_dict(info.config, [("scene.scenario", scenario)]))  # a value, never TOML text
    gallery = render_gallery(world.humans, gallery_settings(world.config))
    humans = info.splits.humans
    if scenario is None or world.scenario.name == (own or load_scenario(info.config["scene"]["scenario"])).name:
        objects = info.splits.objects
    else:  # another scenario: its own objects, split as a sweep would, keeping the held-out half
        config = world.config
        objects = split_assets(gallery.identity, sorted(world.objects()), config.splits, config.dataset.seed).objects
    return world, gallery, AssetPools(humans={"train": humans["train"], "val": humans["val"]}, objects=objects, identity=gallery.identity)


def episode_seed(seed: int, episode: int) -> int:
    return int(np.random.SeedSequence([seed, EPISODE, episode]).generate_state(1, np.uint64)[0] & (2**63 - 1))


def redraw_seed(seed: int, attempt: int) -> int:
    """Scene seed of the `attempt`-th redraw of an episode whose first seed is `seed` (attempt 0: itself)."""
    if attempt == 0:
        return seed
    return int(np.random.SeedSequence([seed, REDRAW, attempt]).generate_state(1, np.uint64)[0] & (2**63 - 1))


def start_offset(mode: str, grid, rng: np.random.Generator) -> tuple[float, float]:
    """(offset_h, offset_v) in metres of an episode's first view. center / any: the face-aligned point (0, 0), half a
    cell off an even grid's lattice; cell: one of the recorded centre cells (the 4 of an even grid, drawn by `rng`),
    where replay's centre walks start; random: anywhere inside the grid."""
    if mode == "random":
        half_h, half_v = (grid.cols - 1) / 2 * grid.spacing, (grid.rows - 1) / 2 * grid.spacing
        return float(rng.uniform(-half_h, half_h)), float(rng.uniform(-half_v, half_v))
    if mode == "cell":
        offsets_h, offsets_v = cell_offsets(grid.cols, grid.rows, grid.spacing)
        pick_h, pick_v = rng.integers(0, 2, size=2)
        return (float(offsets_h[(grid.cols - 1) // 2 + (grid.cols % 2 == 0) * pick_h]),
                float(offsets_v[(grid.rows - 1) // 2 + (grid.rows % 2 == 0) * pick_v]))
    return 0.0, 0.0


def start_with_a_face(views: Callable[[int], tuple], seed: int, redraws: int) -> tuple[int, int, object, Callable]:
    """(attempt, scene seed, staged scene, view) of the first of `redraws` + 1 placements (seeds `redraw_seed(seed, 0..)`)
    whose start view (0, 0) shows a face; the last one tried when none does. `views(seed)` -> (staged, view)."""
    for attempt in range(redraws + 1):
        scene_seed = redraw_seed(seed, attempt)
        staged, view = views(scene_seed)
        if view(0, 0).detected:
            break
    return attempt, scene_seed, staged, view


def window_jpeg(frame) -> tuple[bytes, tuple[int, int], tuple[int, int]]:
    """The rendered window of a view's frame as JPEG, with its full-frame origin and its size (w, h)."""
    from schemas.samples import encode_face

    rgb = frame.rgb
    return encode_face(rgb, 85), (int(frame.origin[0]), int(frame.origin[1])), (int(rgb.shape[1]), int(rgb.shape[0]))


def lost_moves(lost: set, ih: int, iv: int) -> frozenset:
    """The moves of MOVES that go from cell (ih, iv) onto a cell of `lost` (where the face was not seen)."""
    return frozenset(m for m in MOVES if (ih + m[0], iv + m[1]) in lost)


class EpisodeWorker:
    def __init__(self, setup: EpisodeSetup):
        self.setup = setup
        self.stager, self.observer = camera_rig(setup.resolved, setup.pools)
        self.recording = False  # this episode is logged to Rerun: views keep their rendered window
        self.policies = {name: make_policy(name, checkpoint=setup.checkpoint, soft=setup.soft, none_threshold=setup.none_threshold,
                                           acts_when_lost=setup.projected_crops) if name == "model" else make_policy(name)
                         for name in setup.policies}

    def views(self, seed: int):
        """Stage the scene of `seed`; return (staged scene, view(ih, iv) -> LiveView, cached per lattice cell)."""
        setup, config = self.setup, self.setup.config
        staged = self.stager.stage(seed, "val")
        start = start_offset(setup.start, config.grid, staged.rng)
        cache: dict[tuple[int, int], LiveView] = {}

        def view(ih: int, iv: int) -> LiveView:
            if (ih, iv) not in cache:
                off_h, off_v = start[0] + ih * setup.step_size, start[1] + iv * setup.step_size
                position, forward = camera_pose(staged.human.face_center, config.grid.distance, config.grid.aim, off_h, off_v)
                staged.scene.set_camera(position, forward)
                cell = observe_cell(self.observer, staged.scene, staged.human, config.face, embed=True,
                                    projected=setup.projected_crops, keep_frame=self.recording).matched(setup.gallery, staged.human.human_id)
                match = cell.match
                cache[(ih, iv)] = LiveView(
                    off_h, off_v, (float(position[0]), float(position[1]), float(position[2])), float(cell.view.occlusion),
                    match is not None, match.score if match else 0.0, match.true_score if match else 0.0,
                    match.correct if match else False, cell.crops if cell.detected else None,
                    None if cell.detected else cell.crops,
                    feature_vector(match is not None, cell.pipeline_outputs(), config.camera.width, config.camera.height),
                    window_jpeg(cell.view.frame) if self.recording else None)
            return cache[(ih, iv)]

        return staged, view

    def first_view(self, seed: int) -> tuple[int, int, object, Callable[[int, int], LiveView]]:
        """(attempt, its seed, staged scene, view) of the episode whose first seed is `seed`: `start_with_a_face`."""
        return start_with_a_face(self.views, seed, self.setup.max_redraws if self.setup.start != "any" else 0)

    def run(self, plan: EpisodePlan) -> list[dict]:
        setup = self.setup
        self.recording = plan.episode < setup.rerun_episodes
        attempt, seed, staged, view = self.first_view(plan.seed)
        rows = []
        media = EpisodeMedia(Path(setup.media_dir), episode_folder(plan.episode), f"episode {plan.episode}") if plan.episode < setup.media_episodes else None
        root = episode_folder(plan.episode)
        recording = None
        if self.recording:
            from training.media.recording import Recording, log_scene

            recording = Recording(Path(setup.rerun_dir) / f"{root}.rrd", "activeface-eval", setup.rerun_id)
            log_scene(recording, root, staged)
        for index, name in enumerate(setup.policies):
            policy = self.policies[name]
            policy_rng = np.random.default_rng([plan.seed, POLICY, index])
            if hasattr(policy, "begin"):  # a policy with memory starts each flight empty (training.rl.actor.MemoryPolicy)
                policy.begin()
            ih = iv = 0
            last = (0, 0)
            previous = None  # the last view's crops, for two-view policies
            lost = set()  # the cells (by the drone's own odometry) where this policy's flight saw no face
            for step in range(setup.steps + 1):
                current = view(ih, iv)
                if not current.detected:
                    lost.add((ih, iv))
                rows.append({"episode": plan.episode, "policy": name, "step": step, "seed": seed, "start_redraws": attempt,
                             "human_id": staged.human.human_id, "scenario": self.stager.scenario.name,
                             "face_lost": not current.detected, **current.table_row()})
                if step == setup.steps:
                    if media:
                        media.add(name, step, (ih, iv), current, None)
                    if recording:
                        self.log_step(recording, root, name, step, staged, current, None)
                    break
                ctx = Context(current.crops, last, policy_rng,
                              look=lambda dh, dv, ih=ih, iv=iv: view(ih + dh, iv + dv).true_score, projected=current.projected,
                              previous=previous, features=current.features, left=setup.steps - step,
                              avoid=lost_moves(lost, ih, iv))
                previous = current.crops
                last = policy.decide(ctx)
                if media:
                    media.add(name, step, (ih, iv), current, tuple(int(m) for m in last))
                if recording:
                    self.log_step(recording, root, name, step, staged, current, tuple(int(m) for m in last))
                ih, iv = ih + last[0], iv + last[1]
        if media:
            media.write(lambda cell: self.camera_frame(staged, view(*cell)))
        if recording:
            recording.close()
        self.recording = False
        return rows

    def log_step(self, recording, root: str, policy: str, step: int, staged, view: LiveView, move) -> None:
        from training.media.recording import log_view

        config = self.setup.config
        _, forward = camera_pose(staged.human.face_center, config.grid.distance, config.grid.aim, view.offset_h, view.offset_v)
        log_view(recording, root, policy, step, view, move, forward, config.camera)

    def camera_frame(self, staged, view: LiveView) -> np.ndarray:
        """The drone camera's whole RGB frame at `view` (cached views leave the camera where it last rendered)."""
        config = self.setup.config
        staged.scene.set_camera(*camera_pose(staged.human.face_center, config.grid.distance, config.grid.aim,
                                             view.offset_h, view.offset_v))
        self.stager.renderer.set_window(None)
        return self.stager.renderer.render(depth=False).rgb.copy()

    def close(self) -> None:
        self.stager.renderer.close()


_WORKER: EpisodeWorker | None = None


def init_worker(setup: EpisodeSetup) -> None:
    import torch

    torch.set_num_threads(1)
    global _WORKER
    _WORKER = EpisodeWorker(setup)


def run_episode(plan: EpisodePlan) -> list[dict]:
    return _WORKER.run(plan)
