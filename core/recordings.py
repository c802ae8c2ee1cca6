"""Rerun recordings (.rrd), the parts every writer shares: the optional rerun-sdk, a recording written whole or
not at all, arrows on a grid image, merging parts, and reading a recording back with Rerun's own reader.

    rec = Recording("episodes.rrd", "activeface-eval", "v1.1.0-…-eval-seed0")
    rec.at(3); rec.log("episode-0000/model/score", rec.rr.Scalars(0.91)); rec.close()
    read_entities("episodes.rrd")        # {"/episode-0000/model/score": {3}, ...}

The loggers are training/media/recording.py (episodes, replay walks) and datacards/recording.py (a version's scenes).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from core.errors import UserError

RERUN_VERSION = "0.41.0"  # the pin of pyproject's `rerun` extra
STEP = "step"  # the timeline every step is logged on
WORLD_UP = np.array([0.0, 0.0, 1.0])
CELL_PIXELS = 12  # a grid image's pixels a cell


class RecordingError(UserError, RuntimeError):
    """A Rerun recording cannot be written (rerun-sdk missing, a bad path)."""


def rerun():
    try:
        import rerun as rr
    except ImportError as exc:
        raise RecordingError(f"--rerun needs rerun-sdk, an optional extra: pip install 'rerun-sdk=={RERUN_VERSION}' "
                             "(or pip install -e '.[rerun]'; make setup-dev installs it)") from exc
    return rr


def camera_axes(forward: np.ndarray, up: np.ndarray = WORLD_UP) -> np.ndarray:
    """The rotation from Rerun's camera frame (x right, y down, z forward) to the world, as a 3x3 matrix."""
    ahead = np.asarray(forward, np.float64) / np.linalg.norm(forward)
    right = np.cross(ahead, up)
    right = right / (np.linalg.norm(right) or 1.0)
    down = np.cross(ahead, right)
    return np.stack([right, down, ahead], axis=1)


class Recording:
    """One .rrd being written (to a hidden sibling, moved into place by `close`)."""

    def __init__(self, path: str | Path, application: str, recording_id: str):
        self.rr = rerun()
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.partial = self.path.with_name(f".{self.path.name}.partial")
        self.stream = self.rr.RecordingStream(application, recording_id=recording_id)
        self.stream.save(str(self.partial))

    def log(self, entity: str, archetype, static: bool = False) -> None:
        self.stream.log(entity, archetype, static=static)

    def at(self, step: int) -> None:
        self.stream.set_time(STEP, sequence=int(step))

    def close(self) -> Path:
        self.stream.flush()
        self.stream.disconnect()
        self.partial.replace(self.path)
        return self.path


def arrows(gx: np.ndarray, gy: np.ndarray, dh: np.ndarray, dv: np.ndarray, rows: int, cell: int) -> tuple[np.ndarray, np.ndarray]:
    """(origins, vectors) in the grid image's pixels (`cell` pixels a cell, row 0 at the bottom) of moves (dh, dv) from cells (gx, gy)."""
    origins = np.stack([(np.asarray(gx) + 0.5) * cell, (rows - np.asarray(gy) - 0.5) * cell], axis=1)
    vectors = np.stack([np.asarray(dh) * cell * 0.8, -np.asarray(dv) * cell * 0.8], axis=1)
    return origins.astype(np.float32), vectors.astype(np.float32)


def merge_recordings(parts: list[Path], out: Path, application: str, recording_id: str) -> Path:
    """One .rrd of every part (the workers' episodes), written beside `out` and moved into place; the parts are removed."""
    rerun()
    from rerun.chunk import LazyChunkStream, RrdReader

    streams = [RrdReader(p).stream() for p in parts]
    partial = out.with_name(f".{out.name}.partial")
    (LazyChunkStream.merge(*streams) if len(streams) > 1 else streams[0]).write_rrd(partial, application_id=application,
                                                                                  recording_id=recording_id)
    partial.replace(out)
    for p in parts:
        p.unlink()
    return out


def read_entities(path: str | Path) -> dict[str, set[int]]:
    """{entity path: the `step` values it was logged at} of an .rrd (static entities: an empty set), by Rerun's own reader."""
    rerun()
    from rerun.chunk import RrdReader

    steps: dict[str, set[int]] = {}
    for chunk in RrdReader(path).stream().to_chunks():
        mine = steps.setdefault(chunk.entity_path, set())
        if STEP in chunk.timeline_names:
            batch = chunk.to_record_batch()
            mine.update(int(v) for v in batch.column(batch.schema.get_field_index(STEP)).to_pylist() if v is not None)
    return steps


def grid_image(score: np.ndarray, detected: np.ndarray, cell: int = CELL_PIXELS) -> np.ndarray:
    """A scene's true-score grid as RGB (viridis, 0-1; grey: no face), row 0 at the bottom, `cell` pixels a cell."""
    from matplotlib import colormaps

    rgb = (255 * colormaps["viridis"](np.clip(np.nan_to_num(score), 0, 1))[..., :3]).astype(np.uint8)
    rgb[~np.asarray(detected).astype(bool)] = 170
    return np.repeat(np.repeat(rgb[::-1], cell, axis=0), cell, axis=1)
