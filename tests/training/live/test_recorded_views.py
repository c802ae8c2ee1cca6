"""Live views from a recorded cell are the recorded views: what makes replay's centre walks and `--start cell` episodes
the same experiment (docs/results.md, "Does replay predict live?")."""

import numpy as np
import pyarrow.parquet as pq
import pytest

from schemas.info import open_version
from training.live.episodes import EpisodeSetup, EpisodeWorker, val_world

pytestmark = pytest.mark.slow


def test_a_cell_start_sees_the_recorded_cell_and_its_neighbours(smoke_run):
    _, path = smoke_run
    version = open_version(path)
    resolved, gallery, pools = val_world(version.info)
    config = resolved.config
    setup = EpisodeSetup(resolved=resolved, gallery=gallery, pools=pools, policies=("stay",), steps=1, step_size=config.grid.spacing,
                         start="cell", checkpoint=None, soft=False, none_threshold=0.0)
    worker = EpisodeWorker(setup)
    try:
        scene = next(r for r in pq.read_table(path / "scenes.parquet").to_pylist() if r["split"] == "val")
        scores = {(r["gx"], r["gy"]): r for r in pq.read_table(version.path / "scores").to_pylist() if r["scene_id"] == scene["scene_id"]}
        _, view = worker.views(scene["seed"])
        start = view(0, 0)
        cell = next(k for k, r in scores.items() if np.isclose(r["offset_h"], start.offset_h) and np.isclose(r["offset_v"], start.offset_v))
        assert cell[0] in ((config.grid.cols - 1) // 2, config.grid.cols // 2) and cell[1] in ((config.grid.rows - 1) // 2, config.grid.rows // 2)
        seen = []
        for dh, dv in ((0, 0), (1, 0), (-1, 1), (0, -1)):  # the start and some neighbours, as a walk sees them
            live, recorded = view(dh, dv), scores[(cell[0] + dh, cell[1] + dv)]
            assert live.detected == recorded["detected"]
            assert live.true_score == pytest.approx(recorded["true_score"] or 0.0, abs=1e-6)
            assert live.occlusion == pytest.approx(recorded["occlusion"], abs=1e-6)
            seen.append(live.detected)
        assert any(seen), "the smoke val scene shows no face near its centre: the check compares nothing"
    finally:
        worker.close()
