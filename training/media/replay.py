"""Replay's media: for a few val scenes, every policy's walk from one start on the score landscape (the
interior start nearest the centre that shows a face),
and the recorded face crops along each walk as video, filmstrip and side by side.

    scenes = write_replay_media(version, grids, walks, start_cells, count=3, column="plan", folder=out / "media")
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from core.recordings import grid_image
from schemas.samples import DEPTH, FACE
from training.media.episodes import EpisodeMedia, scene_folder
from training.media.frames import decode_crop, write_png
from training.media.landscape import walks_figure

FRAME = 320  # replay's video frame: the recorded crop, enlarged
LANDSCAPE = "landscape.png"  # the scrubber's map: the score grid (core.recordings.grid_image)


@dataclass(frozen=True)
class RecordedView:
    """A recorded cell as EpisodeMedia reads a view."""

    true_score: float
    detected: bool
    crops: tuple[bytes, bytes] | None  # face.jpg, depth.png


def chosen_starts(grids, start_cells: np.ndarray, count: int) -> list[int]:
    """Per scene (the first `count`), the index of its start nearest the grid's centre that shows a face
    (else its start nearest the centre); ties go to the first."""
    _, rows, cols = grids.shape
    centre = np.array([(rows - 1) / 2, (cols - 1) / 2])
    chosen = []
    for s in range(min(count, grids.shape[0])):
        mine = np.flatnonzero(start_cells[:, 0] == s)
        if not len(mine):
            continue
        seen = grids.detected[start_cells[mine, 0], start_cells[mine, 1], start_cells[mine, 2]]
        distance = np.hypot(*(start_cells[mine, 1:] - centre).T) + 1e6 * ~seen  # a start without a face comes last
        chosen.append(int(mine[np.argmin(distance)]))
    return chosen


def write_replay_media(version, grids, walks: dict[str, dict], start_cells: np.ndarray, count: int, column: str | None,
                       folder: Path) -> list[tuple[int, str]]:
    """[(scene id, sub-folder)] written under `folder`; `walks`: {policy: walk() output} from `start_cells`."""
    from training.crops.reader import shard_index
    from training.offline.walks import label_moves

    shards = shard_index([str(p) for p in version.shard_files(grids.split)])
    labels = grids.table(label_moves(version, grids, column)) if column else None

    def crops(s: int, y: int, x: int) -> tuple[bytes, bytes] | None:
        key = grids.keys[s, y, x]
        return tuple(shards.read(key, (FACE, DEPTH))) if key and grids.detected[s, y, x] else None

    def face(s: int, y: int, x: int) -> bytes | None:
        both = crops(s, y, x)
        return both[0] if both else None

    written = []
    for i in chosen_starts(grids, start_cells, count):
        s = int(start_cells[i, 0])
        scene_id = int(grids.scene_ids[s])
        name = scene_folder(scene_id)
        paths = {policy: (w["gx"][i], w["gy"][i]) for policy, w in walks.items()}
        walks_figure(grids.score[s], grids.detected[s], paths, folder / name / "walks.png",
                     labels=None if labels is None else (labels[0][s], labels[1][s]), column=column,
                     title=f"scene {scene_id}: {len(walks)} policies from the same start")
        write_png(grid_image(grids.score[s], grids.detected[s]), folder / name / LANDSCAPE)
        rows, cols = grids.score[s].shape
        media = EpisodeMedia(folder, name, f"scene {scene_id}", plane=lambda cell: (cell[2], cell[1]),
                             landscape={"image": f"{name}/{LANDSCAPE}", "cols": cols, "rows": rows},
                             axes=("column (+ = the drone's right)", "row (+ = up)"))
        for policy, (gx, gy) in paths.items():
            for step in range(len(gx)):
                y, x = int(gy[step]), int(gx[step])
                view = RecordedView(float(grids.score[s, y, x]), bool(grids.detected[s, y, x]), crops(s, y, x))
                move = None if step == len(gx) - 1 else (int(gx[step + 1]) - x, int(gy[step + 1]) - y)
                media.add(policy, step, (s, y, x), view, move)
        media.write(lambda cell: decode_crop(face(*cell), FRAME))
        written.append((scene_id, name))
    return written
