"""Camera grid geometry.

    from pipelines.sim.grid import cell_offsets, camera_position
    h, v = cell_offsets(cols=20, rows=20, spacing=0.02)   # metres, centred on the face

The grid lies in the plane facing the person at `distance` in front of the face.
gx grows to the drone's right (world +y when the drone looks along -x), gy grows up.
"""

from __future__ import annotations

import numpy as np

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


def camera_pose(face_center: np.ndarray, distance: float, aim: str, offset_h: float, offset_v: float) -> tuple[np.ndarray, np.ndarray]:
    """(position, forward) of the drone camera for one cell: straight ahead, or re-aimed at the face (grid.aim)."""
    position = camera_position(face_center, distance, offset_h, offset_v)
    return position, FORWARD if aim == "straight" else np.asarray(face_center, dtype=np.float64) - position
