"""The sweep's config sections: plain frozen dataclasses, the bottom of the sweep's layers.

    from pipelines.sections import CameraSection, bounded
    camera = CameraSection(fovy=30.0)
    out_of_bounds(camera, "camera")      # [("camera.fovy", 30.0, "between 1 and 120 degrees")] when outside

Lower layers (assets, sim, face) take these sections, never the whole `SweepConfig`
(pipelines/config.py, the top, which loads, overrides and validates). A numeric field
declares its bounds where it is declared, as `schemas.tables.Column` does.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

OPEN_ZERO = "open0"  # a lower bound that excludes 0 itself


def bounded(default: Any, low: Any, high: Any, allowed: str):
    """A field with inclusive bounds (`low` = OPEN_ZERO: > 0); `allowed` says so in an error message."""
    return field(default=default, metadata={"bounds": (low, high), "allowed": allowed})


def out_of_bounds(section: Any, prefix: str) -> list[tuple[str, Any, str]]:
    """(dotted key, value, allowed) of every field of `section` outside its declared bounds."""
    found = []
    for f in dataclasses.fields(section):
        if "bounds" not in f.metadata:
            continue
        value, (low, high) = getattr(section, f.name), f.metadata["bounds"]
        below = value <= 0 if low == OPEN_ZERO else (low is not None and value < low)
        if below or (high is not None and value > high) or value != value:  # value != value: NaN
            found.append((f"{prefix}.{f.name}", value, f.metadata["allowed"]))
    return found


@dataclass(frozen=True)
class DatasetSection:
    name: str = "default"
    version: str = "1.1.0"  # semantic version of the dataset recipe; it selects the defaults of pipelines/versions.py
    seed: int = bounded(0, 0, 4294967295, 'an integer in [0, 2**32)')


@dataclass(frozen=True)
class SplitSection:
    train_scenes: int = bounded(12, 0, None, '>= 0')
    val_scenes: int = bounded(4, 0, None, '>= 0')
    test_scenes: int = bounded(0, 0, None, '>= 0')
    val_humans: int = bounded(7, 1, None, '>= 1')  # humans held out for val (test draws from the same held-out pool)
    val_objects: int = bounded(13, 1, None, '>= 1')
    duplicate_distance: float = bounded(0.12, 0, 2, 'in [0, 2]')  # mean same-view gallery distance below which two humans are one identity
    # Pairs the pack README names as the same face (measured apart by dlib, kept together anyway).
    known_duplicates: tuple[tuple[int, ...], ...] = ((7, 8), (11, 12), (34, 35))


@dataclass(frozen=True)
class GridSection:
    cols: int = bounded(20, 1, 99, 'between 1 and 99 (sample keys hold two digits)')
    rows: int = bounded(20, 1, 99, 'between 1 and 99 (sample keys hold two digits)')
    spacing: float = bounded(0.02, OPEN_ZERO, 1, 'in (0, 1] metres')  # m between neighbouring cells
    distance: float = bounded(2.0, OPEN_ZERO, 50, 'in (0, 50] metres')  # m from the face to the grid plane
    aim: str = "straight"  # "straight": the drone translates; "face": the camera re-aims at the face


@dataclass(frozen=True)
class CameraSection:
    width: int = bounded(640, 32, 4096, 'between 32 and 4096 pixels')
    height: int = bounded(480, 32, 4096, 'between 32 and 4096 pixels')
    fovy: float = bounded(20.0, 1, 120, 'between 1 and 120 degrees')  # vertical field of view, degrees (face box ~90-130 px at 2 m)
    near: float = 0.05  # m; explicit so that close occluders are not clipped
    far: float = bounded(50.0, OPEN_ZERO, 10000, 'in (0, 10000] metres')
    # "face": render only a window around the projected face, with an off-centre frustum of the same
    # camera; "full": the whole frame (equivalence checks, debugging).
    window: str = "face"
    # The render window: a square this many projected face heights wide. 2.5: the saved crop reaches at
    # most 1.23 face heights from the projected centre (6 default scenes, 2400 cells:
    # benchmarks/results/window.json); it also holds the detection window and the alignment chip.
    window_scale: float = 2.5
    # Leave out of the drawn meshes the human's triangles that no cell's window can see (pipelines/sim/culling.py):
    # 37 % of them drawn, the render stage 25 % faster. It changes rasteriser cracks in about 1 cell in 3,000 (one
    # pixel each; the realism numbers unchanged to 3 decimals). On from data version 1.1 (off in 1.0: pipelines/versions.py).
    cull: bool = True


@dataclass(frozen=True)
class SceneSection:
    scenario: str = "indoor"  # a pack of configs/scenarios/ (occluder source, style, ranges) or a *.toml path
    scale_jitter: float = 0.15  # occluder size multiplied by U(1 - j, 1 + j)
    placement_steps: int = bounded(12, 1, 40, 'between 1 and 40')  # bisection steps when sliding the occluder to the target


@dataclass(frozen=True)
class FaceSection:
    backend: str = "dlib"
    runtime: str = "torch"  # runs dlib's ResNet weights: "torch" (fast, same network) or "dlib" itself
    upsample: int = bounded(0, 0, 2, '0, 1 or 2')  # HOG pyramid upsampling
    # Detection window: a square this many projected face heights wide around the projected face.
    # The detector box reaches at most 0.71 face heights; HOG cost grows with the area: 1.8 instead of
    # 2.5 detects 4.6 instead of 7.7 ms per cell and 65.7 % instead of 66.7 % of cells
    # (benchmarks.sweep, 3 scenes x 10x10, both paths). 1.5 (the smallest window holding every box
    # measured, 0.708 face heights) takes ~0.6x the detector time (issue 30, docs/benchmarks.md): the
    # default from data version 1.1 (1.0: 1.8).
    roi_scale: float = 1.5
    crop_height: int = bounded(160, 16, 1024, 'between 16 and 1024')
    crop_width: int = bounded(128, 16, 1024, 'between 16 and 1024')
    crop_margin: float = bounded(0.25, 0, 1, 'in [0, 1]')  # crop = box grown by this fraction on each side
    jpeg_quality: int = bounded(90, 1, 100, 'between 1 and 100')
    # Opt-in: also store the crops of cells without a detection, cut at the projected face box (their
    # score row gets a key, their sample json says detected: false). Left off, versions keep their ids.
    undetected_crops: bool = False
    # Write depth.png at zlib level 4 instead of 6 (schemas/samples.py): the same pixels in ~7 % more bytes,
    # ~1.5 ms less per stored crop (benchmarks/results/depth_png.json). On from data version 1.1.
    fast_png: bool = True
    # Ground-truth occlusion: "depth" draws the face mask once and counts the mask pixels that the colour frame
    # shows nearer than the mask by more than OCCLUSION_DEPTH_TOLERANCE (an occluder in front); "passes" draws
    # the mask alone and with the occluders and compares the counts (data version 1.0). pipelines/sim/render.py.
    occlusion: str = "depth"
    # Detector pyramid: "geometry" scans only the levels whose box can hold a face of the projected size and finds
    # the landmarks in the detection window's pixels (pipelines/face/backends.py: detect); "all" scans every level
    # down to the 80 px window and reads the landmarks from the whole render (data version 1.0).
    pyramid: str = "geometry"


@dataclass(frozen=True)
class GallerySection:
    distance: float = bounded(2.0, OPEN_ZERO, 50, 'in (0, 50] metres')
    elevation: float = bounded(15.0, 0, 80, 'in [0, 80] degrees')  # degrees for the above/below views
    azimuth: float = bounded(20.0, 0, 80, 'in [0, 80] degrees')  # degrees for the left/right views


@dataclass(frozen=True)
class HumanSection:
    """Generated identities (assets.humans = "anny"): pipelines/assets/generated.py, docs/humans.md."""
    count: int = bounded(40, 2, 100_000, 'between 2 and 100000')  # identities 1..count; train and val split them
    seed: int = bounded(0, 0, 4294967295, 'an integer in [0, 2**32)')  # identity i draws from stream [seed, 7, i]
    face_changes: float = bounded(0.35, 0, 1, 'in [0, 1]')  # sd of each of the 119 local face changes (clipped to [-1, 1])
    texture_size: int = bounded(512, 128, 2048, 'between 128 and 2048 pixels')


@dataclass(frozen=True)
class AssetSection:
    # "anny": identities generated from [humans] (open: Apache-2.0 code, CC0 data); "pack": the thesis pack
    # at $ACTIVEFACE_HUMANS or ../shared/assets/humans (research-only); any other value: a pack folder.
    humans: str = "anny"
    objects: str = ""  # empty: <cache>/objects (built by `make assets`)
    cache: str = ""  # empty: $ACTIVEFACE_CACHE, else <repo>/.cache for the pool and ~/.cache/activeface for humans and galleries


@dataclass(frozen=True)
class OutputSection:
    root: str = "data"
    shard_max_count: int = bounded(1000, 1, None, '>= 1')
    shard_max_bytes: int = bounded(200_000_000, 1000000, None, '>= 1000000')


@dataclass(frozen=True)
class EngineSection:
    kind: str = "local"  # "local" process pool or "ray" (a local instance, or the cluster at RAY_ADDRESS)
    workers: int = bounded(2, 1, 256, 'between 1 and 256')
    # Where the sweep workers run the embedding network: "cpu", or "cuda" (an NVIDIA GPU, benchmarks/gpu.sh). Not part
    # of the data recipe; a GPU's descriptors differ from the CPU's in their last bits, as two thread counts' do.
    device: str = "cpu"
