"""The parallax rule: a non-learned policy that reads only the depth crop.

    from training.policies.parallax import ParallaxRule
    rule = ParallaxRule()
    dh, dv = rule.moves(depth_mm)          # depth_mm: (N, H, W) uint16 millimetres -> (N,), (N,) in {-1, 0, +1}

A near occluder shifts opposite to the camera's motion, faster than the face behind it.
So moving away from the side the occluder pixels sit on uncovers the face. The face
depth is a high percentile of the crop's centre (the crop is centred on the face box);
occluder pixels are those clearly nearer than it. On each axis the rule compares the
occluder pixels left / right of the centre (below / above for v) and moves away from
the side that holds more; it stays on an axis when fewer than `min_pixels` occluder
pixels are in view or both sides hold the same number.

Image x grows to the drone's right (+h); image rows grow downward, the grid's v upward.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ParallaxRule:
    margin_m: float = 0.15  # occluder: at least this much nearer than the face
    face_percentile: float = 90.0  # face depth: this percentile of the central box's valid depths
    centre_fraction: float = 0.5  # the central box spans this fraction of the crop per axis
    max_depth_m: float = 4.0  # farther pixels are background, not face
    min_pixels: int = 20  # fewer occluder pixels than this: no occluder in view

    def __post_init__(self):
        if not (self.margin_m > 0 and 0 < self.face_percentile <= 100 and 0 < self.centre_fraction <= 1
                and self.max_depth_m > 0 and self.min_pixels >= 1):
            raise ValueError(f"parallax rule parameters out of range: {self}")

    def face_depth(self, depth_m: np.ndarray, depth_mm: np.ndarray | None = None) -> np.ndarray:
        """(N,) face depth in metres (the `face_percentile` of the central box's valid depths,
        lower value); NaN when the centre holds no valid depth. With `depth_mm` (the same crops as
        uint16 millimetres) the order statistic is taken on those: the same value, sorted faster (1.6x, benchmarks/results/stages.json)."""
        n, height, width = depth_m.shape
        dy, dx = int(height * (1 - self.centre_fraction) / 2), int(width * (1 - self.centre_fraction) / 2)
        centre = depth_m[:, dy:height - dy, dx:width - dx].reshape(n, -1)
        valid = (centre > 0) & (centre < self.max_depth_m)
        count = valid.sum(axis=1)
        rank = np.floor((np.maximum(count, 1) - 1) * self.face_percentile / 100).astype(np.int64)
        if depth_mm is None:
            ordered = np.sort(np.where(valid, centre, np.inf), axis=1)  # invalid values sort last
            out = np.take_along_axis(ordered, rank[:, None], axis=1)[:, 0]
        else:  # metres are mm / 1000, monotone in mm: the k-th of either is the same pixel's value
            centre_mm = np.asarray(depth_mm)[:, dy:height - dy, dx:width - dx].reshape(n, -1)
            ordered = np.sort(np.where(valid, centre_mm, np.iinfo(np.uint16).max).astype(np.uint16), axis=1)
            out = np.take_along_axis(ordered, rank[:, None], axis=1)[:, 0].astype(np.float64) / 1000.0
        return np.where(count > 0, out, np.nan)

    def occluder_mask(self, depth_mm: np.ndarray) -> np.ndarray:
        """(N, H, W) bool: pixels clearly nearer than the face."""
        depth_m = np.asarray(depth_mm, dtype=np.float64) / 1000.0
        if depth_m.ndim != 3:
            raise ValueError(f"depth crops must be (N, H, W), got shape {depth_m.shape}")
        integer = np.asarray(depth_mm).dtype == np.uint16
        face = self.face_depth(depth_m, depth_mm if integer else None)
        limit = np.nan_to_num(face - self.margin_m, nan=-1.0)[:, None, None]
        return (depth_m > 0) & (depth_m < limit)

    def moves(self, depth_mm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        mask = self.occluder_mask(depth_mm)
        n, height, width = mask.shape
        present = mask.reshape(n, -1).sum(axis=1) >= self.min_pixels
        left = mask[:, :, : width // 2].sum(axis=(1, 2))
        right = mask[:, :, width - width // 2:].sum(axis=(1, 2))
        top = mask[:, : height // 2].sum(axis=(1, 2))
        bottom = mask[:, height - height // 2:].sum(axis=(1, 2))
        dh = np.where(present, np.sign(left - right), 0).astype(np.int8)  # occluder left -> move right
        dv = np.where(present, np.sign(bottom - top), 0).astype(np.int8)  # occluder below -> move up
        return dh, dv
