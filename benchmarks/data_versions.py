"""Two versions of the same scenes, cell by cell: what a data version's settings do to the data.

    make dataset VERSION=1.0.0 OUT=/tmp/d && make dataset OUT=/tmp/d          # the default config at 1.0 and 1.1
    python -m benchmarks.data_versions /tmp/d/default/v1.0.0-f70cbaae /tmp/d/default/latest

Both versions must hold the same scenes (the same config but for the settings compared: the scene
draws and occluder placements do not depend on them). Written: the realism report of each
(detected fraction, Spearman(score, occlusion), unoccluded rank-1), and over the cells both hold:
|occlusion difference| percentiles, detections gained and lost, the score change where both
detect, and the detector box's width over the projected face height (what face.pyramid = "geometry"
relies on; benchmarks/results/data_versions.json).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pyarrow as pa

from benchmarks.results import RESULTS, write_result
from schemas.info import SCORES_DIR, open_version
from schemas.tables import SCORES, read_table

KEY = ("scene_id", "gy", "gx")


def scores_of(path: Path) -> pa.Table:
    return pa.concat_tables([read_table(p, SCORES) for p in sorted((path / SCORES_DIR).glob("*.parquet"))])


def box_over_face_height(version) -> dict:
    """The detector box's width over the projected face height, over a version's detected cells (straight grids: the
    face lies grid.distance along the view axis); the range face.pyramid = "geometry" keeps levels for (BOX_RANGE)."""
    from pipelines.config import config_from_dict
    from pipelines.resolved import resolve, version_scenario
    from pipelines.sim.scene import focal_length
    from schemas.tables import SCENES

    config = config_from_dict(version.info.config)
    humans = resolve(config, scenario=version_scenario(version.info)).humans
    scenes = read_table(version.path / "scenes.parquet", SCENES).to_pylist()
    height = {s["scene_id"]: humans.load(s["human_id"]).face_height for s in scenes}
    focal = focal_length(config.camera.fovy, config.camera.height)
    rows = [r for r in scores_of(version.path).to_pylist() if r["detected"]]
    ratio = np.array([(r["box_x1"] - r["box_x0"]) / (height[r["scene_id"]] * focal / config.grid.distance) for r in rows])
    return {"cells": len(ratio), "min": _r(ratio.min()), "p0.1": _r(np.percentile(ratio, 0.1)), "median": _r(np.median(ratio)),
            "p99.9": _r(np.percentile(ratio, 99.9)), "max": _r(ratio.max())} if len(ratio) else {"cells": 0}


def compare(old: Path, new: Path) -> dict:
    a_version, b_version = open_version(old), open_version(new)
    a, b = scores_of(a_version.path), scores_of(b_version.path)
    if a.num_rows != b.num_rows:
        raise SystemExit(f"{old} has {a.num_rows} cells and {new} {b.num_rows}: not the same scenes")
    a, b = (t.sort_by([(k, "ascending") for k in KEY]) for t in (a, b))
    for k in KEY:
        if a.column(k) != b.column(k):
            raise SystemExit(f"{old} and {new} do not hold the same cells ({k} differs): not the same config")
    occ_a, occ_b = (np.asarray(t.column("occlusion").to_numpy(zero_copy_only=False), np.float64) for t in (a, b))
    det_a, det_b = (np.asarray(t.column("detected").to_numpy(zero_copy_only=False), bool) for t in (a, b))
    both = det_a & det_b
    score_a = np.asarray(a.column("true_score").to_numpy(zero_copy_only=False), np.float64)
    score_b = np.asarray(b.column("true_score").to_numpy(zero_copy_only=False), np.float64)
    occ = np.abs(occ_b - occ_a)
    score = score_b[both] - score_a[both]
    return {
        "versions": {"old": a_version.info.version, "new": b_version.info.version},
        "quality": {"old": a_version.info.quality.to_dict(), "new": b_version.info.quality.to_dict()},
        "cells": int(a.num_rows),
        "occlusion_abs_difference": {"p50": _r(np.percentile(occ, 50)), "p99": _r(np.percentile(occ, 99)),
                                     "p99.9": _r(np.percentile(occ, 99.9)), "max": _r(occ.max()),
                                     "cells_over_0.005": int(np.count_nonzero(occ > 0.005)), "identical": int(np.count_nonzero(occ == 0))},
        "face_pixels_identical": bool(a.column("face_pixels") == b.column("face_pixels")),
        "detected_fraction": {"old": _r(det_a.mean()), "new": _r(det_b.mean())},
        "detected_by_old_only": int(np.count_nonzero(det_a & ~det_b)), "detected_by_new_only": int(np.count_nonzero(det_b & ~det_a)),
        "box_over_face_height": {"old": box_over_face_height(a_version), "new": box_over_face_height(b_version)},
        "true_score_change_where_both_detect": {"mean": _r(score.mean()), "mean_abs": _r(np.abs(score).mean()),
                                                "max_abs": _r(np.abs(score).max())} if both.any() else None,
    }


def _r(value) -> float:
    return round(float(value), 6)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("old", type=Path, help="version folder of the older settings")
    parser.add_argument("new", type=Path, help="version folder of the newer settings, the same scenes")
    parser.add_argument("--out", type=Path, default=RESULTS / "data_versions.json", help="result JSON (default: %(default)s)")
    args = parser.parse_args(argv)
    write_result({"benchmark": "data_versions", **compare(args.old, args.new)}, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
