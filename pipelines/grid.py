"""Camera grid geometry and WebDataset keys.

    from pipelines.grid import cell_offsets, camera_position, sample_key
    h, v = cell_offsets(cols=20, rows=20, spacing=0.02)   # metres, centred on the face
    sample_key(12, gy=3, gx=7)                             # 's000012_y03_x07'

The grid lies in the plane facing the person at `distance` in front of the face.
gx grows to the drone's right (world +y when the drone looks along -x), gy grows up.
"""

from __future__ import annotations

import re

import numpy as np

KEY_PATTERN = re.compile(r"s(\d{6})_y(\d{2})_x(\d{2})")
FORWARD = np.array([-1.0, 0.0, 0.0])  # the drone looks at the human along -x
RIGHT = np.array([0.0, 1.0, 0.0])  # drone's right
UP = np.array([0.0, 0.0, 1.0])


def cell_offsets(cols: int, rows: int, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal offsets per column and vertical offsets per row, symmetric about 0."""
    if cols < 1 or rows < 1 or spacing <= 0:
        raise ValueError(f"grid needs cols, rows >= 1 and spacing > 0, got {cols}, {rows}, {spacing}")
    h = (np.arange(cols) - (cols - 1) / 2.0) * spacing
    v = (np.arange(rows) - (rows - 1) / 2.0) * spacing
    return h, v


def camera_position(face_center: np.ndarray, distance: float, offset_h: float, offset_v: float) -> np.ndarray:
    """World position of the drone camera for one cell."""
    return np.asarray(face_center, dtype=np.float64) - distance * FORWARD + offset_h * RIGHT + offset_v * UP


def sample_key(scene_id: int, gy: int, gx: int) -> str:
    """WebDataset key of a cell; no dots, since WebDataset splits keys on the first dot."""
    if not (0 <= scene_id < 1_000_000 and 0 <= gy < 100 and 0 <= gx < 100):
        raise ValueError(f"key fields out of range: scene_id={scene_id}, gy={gy}, gx={gx}")
    return f"s{scene_id:06d}_y{gy:02d}_x{gx:02d}"


def parse_key(key: str) -> tuple[int, int, int]:
    """Inverse of sample_key: (scene_id, gy, gx)."""
    match = KEY_PATTERN.fullmatch(key)
    if match is None:
        raise ValueError(f"{key!r} is not a sample key like 's000012_y03_x07'")
    scene_id, gy, gx = (int(g) for g in match.groups())
    return scene_id, gy, gx
