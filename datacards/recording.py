"""A version's scenes as a Rerun recording: per scene the recorded true-score grid as an image and each label
column's moves as arrows on it (rerun-sdk, an optional extra).

    path = write_scene_recording(open_version("data/default/latest"), Path("scenes.rrd"), scenes_per_split=24)

Entity paths (all static): scene-<nnnnnn>/grid (the image; grey: no face) and scene-<nnnnnn>/grid/<column>
(arrows). Open it with `rerun scenes.rrd`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from core.recordings import CELL_PIXELS, Recording, arrows, grid_image
from schemas.info import SCENES_FILE, DatasetVersion
from schemas.tables import LABEL_KEYS, SCENES, SCORES, label_steps, read_table


def write_scene_recording(version: DatasetVersion, path: Path, scenes_per_split: int = 24) -> Path:
    from datacards.viewer import _scene_rows
    from labelers.store import read_labels

    info = version.info
    rows, cols = info.grid.rows, info.grid.cols
    scenes = read_table(version.file(SCENES_FILE), SCENES)
    scores = pa.concat_tables([read_table(p, SCORES) for p in version.scores_files()])
    labels, _ = read_labels(version)
    methods = [n for n in labels.column_names if n not in LABEL_KEYS] if labels is not None else []
    rec = Recording(path, "activeface-card", f"{info.version}-scenes")
    rr = rec.rr
    for row in _scene_rows(scenes, scenes_per_split):
        scene_id = row["scene_id"]
        root = f"scene-{scene_id:06d}"
        mine = scores.filter(pc.equal(scores.column("scene_id"), scene_id))
        gx, gy = mine.column("gx").to_numpy(), mine.column("gy").to_numpy()
        score, detected = np.zeros((rows, cols)), np.zeros((rows, cols), bool)
        detected[gy, gx] = mine.column("detected").to_numpy(zero_copy_only=False).astype(bool)
        score[gy, gx] = np.nan_to_num(mine.column("true_score").to_numpy(zero_copy_only=False).astype(np.float64))
        rec.log(root, rr.TextDocument(f"split {row['split']}, human {row['human_id']}, occluders "
                                      f"{', '.join(o['object_id'] for o in row['occluders']) or '(none)'}, "
                                      f"centre occlusion {row['center_occlusion']:.2f}"), static=True)
        rec.log(f"{root}/grid", rr.Image(grid_image(score, detected)), static=True)
        if labels is None:
            continue
        here = labels.filter(pc.equal(labels.column("scene_id"), scene_id))
        lx, ly = here.column("gx").to_numpy(), here.column("gy").to_numpy()
        for name in methods:
            dh, dv, valid = label_steps(here.column(name))
            moving = valid & ((dh != 0) | (dv != 0))
            origins, vectors = arrows(lx[moving], ly[moving], dh[moving], dv[moving], rows, CELL_PIXELS)
            rec.log(f"{root}/grid/{name}", rr.Arrows2D(origins=origins, vectors=vectors), static=True)
    return rec.close()
