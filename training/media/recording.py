"""Rerun recordings of live episodes and replay walks (rerun-sdk, an optional extra; core/recordings.py holds the shared parts).

    rec = Recording(out / ".rerun-parts" / "episode-0003.rrd", "activeface-eval", recording_id)   # one worker's part
    log_scene(rec, "episode-0003", staged)                    # the face and every occluder as 3D boxes (static)
    log_view(rec, "episode-0003", "model", step, view, move, forward, camera)   # one step of one policy
    rec.close()                                               # the evaluator merges the parts into <out>/episodes.rrd
    write_replay_recording(version, grids, walks, starts, 3, "plan", out / "walks.rrd", recording_id)

Live entity paths (timeline `step`): <episode>/world/face and <episode>/world/occluders (boxes); per policy
<episode>/<policy>/camera (pose and pinhole) with camera/image (the window the drone rendered), face, depth,
score, true_score, detected and move. Replay: <scene>/grid (the recorded score grid as an image) with
grid/labels (the label column's moves as arrows) and grid/<policy> (the walk's cell, and its moves so far as
arrows); per policy <scene>/<policy>/face, depth, score, detected. Open a recording with `rerun file.rrd`.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from core.recordings import CELL_PIXELS, Recording, arrows, camera_axes, grid_image

FACE_HALF_WIDTH = 0.08  # the face box's half width and depth (m); its height is the human's face height


def log_scene(rec: Recording, root: str, staged) -> None:
    """The staged scene's face and occluders as 3D boxes (world metres, static)."""
    rr = rec.rr
    human = staged.human
    rec.log(f"{root}/world/face", rr.Boxes3D(centers=[human.face_center], half_sizes=[[FACE_HALF_WIDTH, FACE_HALF_WIDTH, human.face_height / 2]],
                                             labels=[f"human {human.human_id}"], colors=[[60, 200, 90]]), static=True)
    if staged.placed:
        centres, halves, turns, names = [], [], [], []
        for placed in staged.placed:
            verts = np.concatenate([part.vert for part in placed.occluder.parts])
            centres.append(placed.position)
            halves.append((verts.max(0) - verts.min(0)) / 2 * placed.scale)
            w, x, y, z = placed.quaternion
            turns.append(rr.Quaternion(xyzw=[x, y, z, w]))
            names.append(placed.occluder.object_id)
        rec.log(f"{root}/world/occluders", rr.Boxes3D(centers=centres, half_sizes=halves, quaternions=turns, labels=names,
                                                      colors=[[230, 60, 60]] * len(names)), static=True)


def log_view(rec: Recording, root: str, policy: str, step: int, view, move: tuple[int, int] | None, forward: np.ndarray,
             camera) -> None:
    """One step of one policy: the camera's pose and pinhole, the window it rendered (when the view kept it), the
    crops (cleared when the face is lost), the score, true-identity score and detection, and the move taken."""
    rr = rec.rr
    rec.at(step)
    base = f"{root}/{policy}"
    rec.log(f"{base}/camera", rr.Transform3D(translation=view.position, mat3x3=camera_axes(forward)))
    focal = camera.height / 2 / math.tan(math.radians(camera.fovy) / 2)
    if view.window is not None:
        jpeg, (ox, oy), (w, h) = view.window
        rec.log(f"{base}/camera", rr.Pinhole(focal_length=focal, principal_point=[camera.width / 2 - ox, camera.height / 2 - oy],
                                             resolution=[w, h], image_plane_distance=0.2))
        rec.log(f"{base}/camera/image", rr.EncodedImage(contents=jpeg, media_type="image/jpeg"))
    else:
        rec.log(f"{base}/camera", rr.Pinhole(focal_length=focal, resolution=[camera.width, camera.height], image_plane_distance=0.2))
    if view.detected and view.crops:
        rec.log(f"{base}/face", rr.EncodedImage(contents=view.crops[0], media_type="image/jpeg"))
        rec.log(f"{base}/depth", rr.EncodedDepthImage(view.crops[1], media_type="image/png", meter=1000.0))
    else:
        rec.log(f"{base}/face", rr.Clear(recursive=False))
        rec.log(f"{base}/depth", rr.Clear(recursive=False))
    for name, value in (("score", view.score), ("true_score", view.true_score), ("detected", float(view.detected))):
        rec.log(f"{base}/{name}", rr.Scalars(float(value)))
    rec.log(f"{base}/move", rr.TextLog("end" if move is None else f"{move[0]:+d} {move[1]:+d}"))


def write_replay_recording(version, grids, walks: dict[str, dict], start_cells: np.ndarray, count: int, column: str | None,
                           path: Path, recording_id: str) -> Path:
    """The walks of the first `count` scenes (from the start media draws: nearest the centre with a face) as one recording."""
    from schemas.samples import DEPTH, FACE
    from training.crops.reader import shard_index
    from training.media.episodes import scene_folder
    from training.media.landscape import label_arrows
    from training.media.replay import chosen_starts
    from training.offline.walks import label_moves

    shards = shard_index([str(p) for p in version.shard_files(grids.split)])
    labels = grids.table(label_moves(version, grids, column)) if column else None
    rec = Recording(path, "activeface-replay", recording_id)
    rr = rec.rr
    for i in chosen_starts(grids, start_cells, count):
        s = int(start_cells[i, 0])
        root = scene_folder(int(grids.scene_ids[s]))
        rows = grids.score.shape[1]
        rec.log(f"{root}/grid", rr.Image(grid_image(grids.score[s], grids.detected[s])), static=True)
        if labels is not None:
            (xs, ys, dh, dv), _ = label_arrows(labels[0][s], labels[1][s])
            origins, vectors = arrows(xs, ys, dh, dv, rows, CELL_PIXELS)
            rec.log(f"{root}/grid/labels", rr.Arrows2D(origins=origins, vectors=vectors, colors=[[255, 255, 255]]), static=True)
        for policy, walk in walks.items():
            gx, gy = np.asarray(walk["gx"][i]), np.asarray(walk["gy"][i])
            for step in range(len(gx)):
                y, x = int(gy[step]), int(gx[step])
                rec.at(step)
                cell, _ = arrows([x], [y], [0], [0], rows, CELL_PIXELS)
                rec.log(f"{root}/grid/{policy}", rr.Points2D(cell, radii=CELL_PIXELS / 3, labels=[policy]))
                if step:
                    origins, vectors = arrows(gx[:step], gy[:step], np.diff(gx[:step + 1]), np.diff(gy[:step + 1]), rows, CELL_PIXELS)
                    rec.log(f"{root}/grid/{policy}/path", rr.Arrows2D(origins=origins, vectors=vectors / 0.8))
                key, seen = grids.keys[s, y, x], bool(grids.detected[s, y, x])
                if key and seen:
                    face, depth = shards.read(key, (FACE, DEPTH))
                    rec.log(f"{root}/{policy}/face", rr.EncodedImage(contents=face, media_type="image/jpeg"))
                    rec.log(f"{root}/{policy}/depth", rr.EncodedDepthImage(depth, media_type="image/png", meter=1000.0))
                else:
                    rec.log(f"{root}/{policy}/face", rr.Clear(recursive=False))
                    rec.log(f"{root}/{policy}/depth", rr.Clear(recursive=False))
                rec.log(f"{root}/{policy}/score", rr.Scalars(float(grids.score[s, y, x])))
                rec.log(f"{root}/{policy}/detected", rr.Scalars(float(seen)))
    return rec.close()
