"""Procedural street props for the "urban" scenario: poles, traffic signs and lights, trees, bins.

    from pipelines.assets.urban import build_urban
    props = build_urban(numpy.random.default_rng(0), count=60)   # Occluders, upright, sized like street furniture

Deterministic for the generator's seed; split train/val like the object pool.
"""

from __future__ import annotations

import numpy as np

from pipelines.assets import procedural_objects
from pipelines.assets.occluder import PROCEDURAL_LICENSE, Occluder, make_occluder


def build_urban(rng: np.random.Generator, count: int) -> list[Occluder]:
    props = []
    shares = np.array([share for _, share, _, _ in procedural_objects.URBAN_RECIPES])
    kinds = rng.choice(len(shares), size=count, p=shares / shares.sum())
    for index, k in enumerate(kinds):
        kind, _, height_range, make = procedural_objects.URBAN_RECIPES[int(k)]
        pieces = [(mesh.vertices, mesh.faces, rgba) for mesh, rgba in make(rng)]
        height = float(rng.uniform(*height_range))
        verts = np.concatenate([p[0] for p in pieces])
        extent = np.ptp(verts, axis=0)
        size = height * float(extent.max() / extent[2])  # largest extent such that the height is `height`
        props.append(make_occluder(f"urban-{kind.replace('_', '-')}-{index:03d}", kind, "procedural", PROCEDURAL_LICENSE,
                                   f"procedural_objects.{make.__name__}", round(size, 3), pieces))
    return props
