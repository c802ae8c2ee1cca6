"""One live episode's media, for every policy that flew it: camera video, crop filmstrip, side-by-side figure.

    media = EpisodeMedia(out / "media", episode_folder(0), "episode 0")
    media.add("model", step, (ih, iv), view, move)       # every step of every policy (view: a LiveView)
    media.write(frame_of)                                # frame_of((ih, iv)) -> RGB camera frame; rendered once per cell

Writes media/<name>/<policy>.mp4, <policy>-filmstrip.png and side-by-side.png (live: name episode-<nnnn>;
replay, whose frames are the recorded crops enlarged: scene-<nnnn>).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from core.figures import pyplot, save_figure
from core.video import write_mp4
from training.media.frames import StepNote, annotate_frame, crop_tile, filmstrip, write_png

FPS = 2  # one step per half second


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
    steps: dict[str, list[tuple[int, tuple[int, int], object, tuple[int, int] | None]]] = field(default_factory=dict)

    def add(self, policy: str, step: int, cell: tuple[int, int], view, move: tuple[int, int] | None) -> None:
        """One step of `policy`, in order: its number, the cell (the key of its camera frame), the view, the move taken from it."""
        self.steps.setdefault(policy, []).append((step, cell, view, move))

    def notes(self, policy: str) -> list[StepNote]:
        return [StepNote(policy, step, move, view.true_score, view.detected) for step, _, view, move in self.steps[policy]]

    def write(self, frame_of: Callable[[tuple[int, int]], np.ndarray]) -> list[Path]:
        out = self.folder / self.name
        frames: dict[tuple[int, int], np.ndarray] = {}
        written, strips = [], {}
        for policy, steps in self.steps.items():
            notes = self.notes(policy)
            video = []
            for (_, cell, _, _), note in zip(steps, notes):
                if cell not in frames:
                    frames[cell] = frame_of(cell)
                video.append(annotate_frame(frames[cell], note))
            written.append(write_mp4(video, out / f"{file_stem(policy)}.mp4", FPS))
            strips[policy] = filmstrip([crop_tile(view.crops[0] if view.crops else None, note)
                                        for (_, _, view, _), note in zip(steps, notes)])
            path = out / f"{file_stem(policy)}-filmstrip.png"
            write_png(strips[policy], path)
            written.append(path)
        written.append(self.side_by_side(strips, out / "side-by-side.png"))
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
