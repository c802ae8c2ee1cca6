"""An occluder object: meshes in one colour per part, centred and scaled to a real size.

    from pipelines.assets.occluder import make_occluder
    occluder = make_occluder("proc-box-00", "box", "procedural", PROCEDURAL_LICENSE, "procedural_objects.box",
                             0.3, [(vert, face, (0.8, 0.2, 0.2, 1.0))])

Every object is centred at its bounding-box centre, z up, rescaled so that its largest
extent is `size_m`, and split into parts of one colour each.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.errors import UserError

MAX_TRIANGLES = 30_000
PROCEDURAL_LICENSE = "MIT (activeface procedural)"


class OccluderPoolError(UserError):
    """The occluder pool is missing, incomplete or corrupt (message says how to fix it)."""


@dataclass(frozen=True)
class OccluderPart:
    vert: np.ndarray  # (N, 3) float32, metres, object frame, centred at the bbox centre
    face: np.ndarray  # (F, 3) int32 triangles
    rgba: tuple[float, float, float, float]

    def __eq__(self, other):
        return (isinstance(other, OccluderPart) and self.rgba == other.rgba
                and np.array_equal(self.vert, other.vert) and np.array_equal(self.face, other.face))


@dataclass(frozen=True)
class Occluder:
    object_id: str  # stable and filename-safe, e.g. "pybullet-duck", "proc-monitor-03"
    kind: str  # what it is: "duck", "mug", "monitor", ...
    source: str  # "pybullet==3.2.7" | "robosuite==1.5.2" | "metaworld==3.1.1" | "procedural"
    license: str
    source_path: str  # path inside the wheel, or the generator name for procedural objects
    size_m: float  # largest bbox extent (m)
    parts: tuple[OccluderPart, ...]

    @property
    def n_tri(self) -> int:
        return sum(len(p.face) for p in self.parts)


def _clean(vert: np.ndarray, face: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Drop degenerate triangles (repeated index or ~zero area) and unused vertices."""
    vert = np.asarray(vert, dtype=np.float64).reshape(-1, 3)
    face = np.asarray(face, dtype=np.int64).reshape(-1, 3)
    if len(face) == 0:
        return vert[:0], face
    a, b, c = vert[face[:, 0]], vert[face[:, 1]], vert[face[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    scale = max(float(np.ptp(vert, axis=0).max()), 1e-12)
    distinct = (face[:, 0] != face[:, 1]) & (face[:, 1] != face[:, 2]) & (face[:, 0] != face[:, 2])
    face = face[distinct & (area > 1e-10 * scale * scale)]
    used, inverse = np.unique(face, return_inverse=True)
    return vert[used], inverse.reshape(-1, 3)


def make_occluder(object_id: str, kind: str, source: str, license: str, source_path: str,
                  size_m: float, pieces: list[tuple[np.ndarray, np.ndarray, tuple]]) -> Occluder:
    """Merge `(vert, face, rgba)` pieces by colour, centre at the bbox centre, scale to `size_m`."""
    by_colour: dict[tuple, list[tuple[np.ndarray, np.ndarray]]] = {}
    for vert, face, rgba in pieces:
        vert, face = _clean(vert, face)
        if len(face):
            rgba = tuple(round(float(x), 4) for x in rgba[:3]) + (1.0,)   # occluders are opaque
            by_colour.setdefault(rgba, []).append((vert, face))
    if not by_colour:
        raise ValueError(f"{object_id}: no triangles left after cleaning")
    merged = []
    for rgba, items in by_colour.items():
        offsets = np.cumsum([0] + [len(v) for v, _ in items[:-1]])
        merged.append((np.concatenate([v for v, _ in items]),
                       np.concatenate([f + o for (_, f), o in zip(items, offsets)]), rgba))
    all_vert = np.concatenate([v for v, _, _ in merged])
    lo, hi = all_vert.min(axis=0), all_vert.max(axis=0)
    centre, extent = (lo + hi) / 2, float((hi - lo).max())
    factor = size_m / extent
    parts = tuple(OccluderPart(((v - centre) * factor).astype(np.float32), f.astype(np.int32), rgba)
                  for v, f, rgba in merged)
    return Occluder(object_id, kind, source, license, source_path, round(extent * factor, 4), parts)
