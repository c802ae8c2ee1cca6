"""One live episode's media, for every policy that flew it: camera video, crop filmstrip, side-by-side figure.

    media = EpisodeMedia(out / "media", episode_folder(0), "episode 0")
    media.add("model", step, (ih, iv), view, move)       # every step of every policy (view: a LiveView)
    media.write(frame_of)                                # frame_of((ih, iv)) -> RGB camera frame; rendered once per cell

Writes media/<name>/<policy>.mp4, <policy>-filmstrip.png, side-by-side.png, and the step scrubber's stills and
data (steps/, steps.json) (live: name episode-<nnnn>; replay, whose frames are the recorded crops enlarged: scene-<nnnn>).
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from core.explorer import move_words
from core.figures import pyplot, save_figure
from core.files import write_bytes_atomic, write_text_atomic
from core.video import write_mp4
from schemas.samples import decode_depth
from training.media.frames import StepNote, annotate_frame, crop_tile, filmstrip, still, write_jpeg, write_png

FPS = 2  # one step per half second
STEPS_DIR = "steps"  # the scrubber's stills, under media/<name>/
STEPS_FILE = "steps.json"  # the scrubber's data, under media/<name>/


def file_stem(policy: str) -> str:
    """A policy name as a file name (your own policies are named package.module:Name)."""
    return re.sub(r"[^A-Za-z0-9_.-]", "_", policy)


def episode_folder(episode: int) -> str:
    return f"episode-{episode:04d}"


def scene_folder(scene_id: int) -> str:
    return f"scene-{scene_id:04d}"


@dataclass
class EpisodeMedia:
    folder: Path
    name: str  # the sub-folder: episode_folder(n) live, scene_folder(id) in replay
    title: str
    steps: dict[str, list[tuple[int, tuple[int, ...], object, tuple[int, int] | None]]] = field(default_factory=dict)
    plane: Callable[[tuple[int, ...]], tuple[float, float]] = lambda cell: (cell[0], cell[1])  # a cell as (x, y) in grid steps
    landscape: dict | None = None  # the scrubber's map under the walks: {image, cols, rows} (replay), none live
    axes: tuple[str, str] = ("grid steps to the drone's right", "grid steps up")

    def add(self, policy: str, step: int, cell: tuple[int, int], view, move: tuple[int, int] | None) -> None:
        """One step of `policy`, in order: its number, the cell (the key of its camera frame), the view, the move taken from it."""
        self.steps.setdefault(policy, []).append((step, cell, view, move))

    def notes(self, policy: str) -> list[StepNote]:
        return [StepNote(policy, step, move, view.true_score, view.detected) for step, _, view, move in self.steps[policy]]

    def write(self, frame_of: Callable[[tuple[int, ...]], np.ndarray]) -> list[Path]:
        out = self.folder / self.name
        frames: dict[tuple[int, ...], np.ndarray] = {}
        for steps in self.steps.values():
            for _, cell, _, _ in steps:
                if cell not in frames:
                    frames[cell] = frame_of(cell)
        written, strips = [], {}
        for policy, steps in self.steps.items():
            notes = self.notes(policy)
            video = [annotate_frame(frames[cell], note) for (_, cell, _, _), note in zip(steps, notes)]
            written.append(write_mp4(video, out / f"{file_stem(policy)}.mp4", FPS))
            strips[policy] = filmstrip([crop_tile(view.crops[0] if view.crops else None, note)
                                        for (_, _, view, _), note in zip(steps, notes)])
            path = out / f"{file_stem(policy)}-filmstrip.png"
            write_png(strips[policy], path)
            written.append(path)
        written.append(self.side_by_side(strips, out / "side-by-side.png"))
        return written + self.write_steps(frames, out)

    def write_steps(self, frames: dict[tuple[int, ...], np.ndarray], out: Path) -> list[Path]:
        """The scrubber's stills, one set per cell visited (policies that meet share them): steps/frame-<cell>.jpg,
        and where a face was detected face-<cell>.jpg (the recorded bytes) and depth-<cell>.jpg (1/depth); then
        steps.json, the scrubber's data (core.explorer.scrubber), paths relative to the media folder."""
        from datacards.viewer import depth_picture

        written, done, policies = [], set(), []
        for policy, steps in self.steps.items():
            spec = {"name": policy, "frames": [], "faces": [], "depths": [], "score": [], "detected": [], "moves": [], "pos": []}
            for _, cell, view, move in steps:
                key = "_".join(str(int(c)) for c in cell)
                seen = bool(view.detected and view.crops)
                if cell not in done:
                    done.add(cell)
                    written.append(write_jpeg(still(frames[cell]), out / STEPS_DIR / f"frame-{key}.jpg"))
                    if seen:
                        written.append(write_bytes_atomic(out / STEPS_DIR / f"face-{key}.jpg", view.crops[0]))
                        if len(view.crops) > 1:
                            written.append(write_jpeg(depth_picture(decode_depth(view.crops[1])), out / STEPS_DIR / f"depth-{key}.jpg"))
                where = f"{self.name}/{STEPS_DIR}"
                spec["frames"].append(f"{where}/frame-{key}.jpg")
                spec["faces"].append(f"{where}/face-{key}.jpg" if seen else None)
                spec["depths"].append(f"{where}/depth-{key}.jpg" if seen and len(view.crops) > 1 else None)
                spec["score"].append(float(view.true_score))
                spec["detected"].append(bool(view.detected))
                spec["moves"].append("" if move is None else move_words(move))
                spec["pos"].append(list(self.plane(cell)))
            policies.append(spec)
        data = {"policies": policies, "steps": max(len(p["score"]) for p in policies), "landscape": self.landscape, "axes": self.axes}
        written.append(write_text_atomic(out / STEPS_FILE, json.dumps(data)))
        return written

    def side_by_side(self, strips: dict[str, np.ndarray], path: Path) -> Path:
        """Every policy's filmstrip, one row each, over the true-identity score per step and (live) the
        camera's path in the plane of the grid."""
        plt = pyplot()
        height, width = next(iter(strips.values())).shape[:2]
        rows = len(strips)
        live = all(hasattr(view, "offset_h") for steps in self.steps.values() for _, _, view, _ in steps)
        fig = plt.figure(figsize=(width / 110 + 1.2, rows * height / 110 + 3.0))
        grid = fig.add_gridspec(rows + 1, 2 if live else 1, height_ratios=[height / 110] * rows + [2.6], hspace=0.25, wspace=0.3)
        for i, (policy, strip) in enumerate(strips.items()):
            ax = fig.add_subplot(grid[i, :])
            ax.imshow(strip)
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_ylabel(policy, rotation=0, ha="right", va="center", fontsize=9)
        fig.axes[0].set_title(f"{self.title}: every policy from the same start", fontsize=10)
        colours = {policy: plt.get_cmap("tab10")(i % 10) for i, policy in enumerate(strips)}  # one colour per policy, both panels
        ax = fig.add_subplot(grid[rows, 0])
        for policy in strips:
            scores = [100 * view.true_score for _, _, view, _ in self.steps[policy]]
            ax.plot(range(len(scores)), scores, marker="o", label=policy, color=colours[policy])
        ax.set_xlabel("step")
        ax.set_xticks(range(max(len(s) for s in self.steps.values())))
        ax.set_ylabel("true-identity score (%)")
        ax.legend(fontsize=8, ncol=min(len(strips), 3))
        if live:
            ax = fig.add_subplot(grid[rows, 1])
            for policy in strips:
                h = [100 * view.offset_h for _, _, view, _ in self.steps[policy]]
                v = [100 * view.offset_v for _, _, view, _ in self.steps[policy]]
                line, = ax.plot(h, v, marker=".", label=policy, color=colours[policy])
                ax.scatter(h[-1:], v[-1:], s=30, color=line.get_color())
            ax.scatter([0], [0], marker="*", s=120, color="red", zorder=3)
            ax.set_xlabel("camera offset, + = right (cm)")
            ax.set_ylabel("+ = up (cm)")
            ax.set_aspect("equal", adjustable="datalim")
        return save_figure(fig, path)
