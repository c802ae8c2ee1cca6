"""MP4 videos every browser plays: H.264 (libx264, yuv420p) in an MP4 with its index at the front.

    from core.video import write_mp4
    write_mp4([frame0, frame1, ...], Path("episode.mp4"), fps=2)    # (H, W, 3) uint8 RGB frames
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from core.errors import ArgumentError
from core.files import atomic_path


def write_mp4(frames: list[np.ndarray], path: str | os.PathLike, fps: int = 2) -> Path:
    """Write RGB frames (all one size) as an H.264 MP4, atomically. Odd sizes are padded to even ones
    (yuv420p needs them)."""
    import av

    if not frames:
        raise ArgumentError(f"{path}: no frames to write")
    height, width = frames[0].shape[:2]
    if any(f.shape != frames[0].shape or f.dtype != np.uint8 or f.ndim != 3 or f.shape[2] != 3 for f in frames):
        raise ArgumentError(f"{path}: frames must all be (H, W, 3) uint8 RGB of one size")
    even = (height + height % 2, width + width % 2)
    with atomic_path(path, suffix=".mp4") as tmp:
        with av.open(str(tmp), "w", options={"movflags": "+faststart"}) as container:
            stream = container.add_stream("libx264", rate=fps)
            stream.width, stream.height, stream.pix_fmt = even[1], even[0], "yuv420p"
            stream.options = {"crf": "20", "preset": "veryfast"}
            for frame in frames:
                if frame.shape[:2] != even:
                    frame = np.pad(frame, ((0, even[0] - height), (0, even[1] - width), (0, 0)))
                for packet in stream.encode(av.VideoFrame.from_ndarray(np.ascontiguousarray(frame), format="rgb24")):
                    container.mux(packet)
            for packet in stream.encode():
                container.mux(packet)
    return Path(path)
