"""Annotated images of one step: the camera's frame with a banner, a face-crop tile with a caption.

    frame = annotate_frame(rgb, StepNote("model", 3, (1, 0), 0.91, True))
    tile = crop_tile(jpeg_bytes_or_None, StepNote(...))        # a lost face is a grey tile marked LOST
    strip = filmstrip([tile0, tile1, ...])

Moves are (dh, dv) in grid steps: + h = the drone's right, + v = up.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from core.explorer import move_words
from schemas.samples import decode_face

FONT = cv2.FONT_HERSHEY_SIMPLEX
GREEN, RED, WHITE, GREY = (60, 200, 90), (230, 60, 60), (255, 255, 255), (110, 110, 110)
TILE = 96  # filmstrip tile side, pixels


@dataclass(frozen=True)
class StepNote:
    """What is drawn on a step's images."""

    policy: str
    step: int
    move: tuple[int, int] | None  # the move taken from this view; None at the last step
    true_score: float  # exp(-d) to the true identity, 0 when lost
    detected: bool
    move_label: str = "move"  # the env draws the move that led here: "last move"


def _arrow(image: np.ndarray, centre: tuple[int, int], move: tuple[int, int] | None, radius: int, colour) -> None:
    """The move as an arrow (image rows grow downwards, so up is -y); a dot for stay."""
    if move is None:
        return
    dh, dv = move
    if dh == 0 and dv == 0:
        cv2.circle(image, centre, max(2, radius // 4), colour, -1, cv2.LINE_AA)
        return
    norm = float(np.hypot(dh, dv))
    tip = (int(centre[0] + radius * dh / norm), int(centre[1] - radius * dv / norm))
    cv2.arrowedLine(image, centre, tip, colour, max(1, radius // 6), cv2.LINE_AA, tipLength=0.4)


def annotate_frame(rgb: np.ndarray, note: StepNote) -> np.ndarray:
    """A copy of the camera's RGB frame with two banners: policy, step, true-identity score and detected or
    LOST above; the move taken from this view below."""
    frame = np.ascontiguousarray(rgb[..., :3], dtype=np.uint8).copy()
    height, width = frame.shape[:2]
    bar = max(20, height // 14)
    scale, thick = bar / 56, max(1, bar // 24)
    baseline = int(bar * 0.7)
    frame[:bar] = (frame[:bar] * 0.25).astype(np.uint8)
    frame[-bar:] = (frame[-bar:] * 0.25).astype(np.uint8)
    text = f"{note.policy}  step {note.step}  score {100 * note.true_score:.1f}%  "
    cv2.putText(frame, text, (8, baseline), FONT, scale, WHITE, thick, cv2.LINE_AA)
    (w, _), _ = cv2.getTextSize(text, FONT, scale, thick)
    state, colour = ("detected", GREEN) if note.detected else ("FACE LOST", RED)
    cv2.putText(frame, state, (8 + w, baseline), FONT, scale, colour, thick, cv2.LINE_AA)
    cv2.putText(frame, f"{note.move_label}: {move_words(note.move)}", (8 + bar, height - bar + baseline), FONT, scale, WHITE, thick, cv2.LINE_AA)
    _arrow(frame, (4 + bar // 2, height - bar // 2), note.move, bar // 2 - 3, WHITE)
    return frame


def decode_crop(jpeg: bytes | None, side: int = TILE) -> np.ndarray:
    """A face crop (JPEG bytes) as a (side, side, 3) RGB tile; grey where there is none."""
    if jpeg is None:
        return np.full((side, side, 3), GREY, np.uint8)
    return cv2.resize(decode_face(jpeg), (side, side), interpolation=cv2.INTER_AREA)


def crop_tile(jpeg: bytes | None, note: StepNote, side: int = TILE) -> np.ndarray:
    """The step's face crop with a caption below: step, score, the move arrow; red frame and LOST when lost."""
    tile = decode_crop(jpeg, side)
    if not note.detected:
        cv2.putText(tile, "LOST", (side // 2 - 26, side // 2 + 7), FONT, 0.6, RED, 2, cv2.LINE_AA)
    colour = GREEN if note.detected else RED
    cv2.rectangle(tile, (0, 0), (side - 1, side - 1), colour, 2)
    caption = np.full((30, side, 3), 255, np.uint8)
    cv2.putText(caption, f"{note.step}: {100 * note.true_score:.0f}%", (4, 20), FONT, 0.45, (30, 30, 30), 1, cv2.LINE_AA)
    _arrow(caption, (side - 14, 15), note.move, 11, (30, 30, 30))
    return np.vstack([tile, caption])


def filmstrip(tiles: list[np.ndarray], gap: int = 4) -> np.ndarray:
    """Tiles of one size side by side on white, `gap` pixels apart."""
    height, width = tiles[0].shape[:2]
    strip = np.full((height, len(tiles) * (width + gap) - gap, 3), 255, np.uint8)
    for i, tile in enumerate(tiles):
        strip[:, i * (width + gap):i * (width + gap) + width] = tile
    return strip


STILL_WIDTH = 400  # the scrubber's frames, pixels wide
STILL_QUALITY = 85


def still(rgb: np.ndarray, width: int = STILL_WIDTH) -> np.ndarray:
    """A camera frame at the scrubber's width (area-averaged; a narrower frame is kept as it is)."""
    rgb = np.ascontiguousarray(rgb[..., :3], dtype=np.uint8)
    height, wide = rgb.shape[:2]
    if wide <= width:
        return rgb
    return cv2.resize(rgb, (width, max(1, round(height * width / wide))), interpolation=cv2.INTER_AREA)


def write_jpeg(image: np.ndarray, path, quality: int = STILL_QUALITY):
    """An RGB image as JPEG, atomically; returns the path."""
    from core.files import write_bytes_atomic
    from schemas.samples import encode_face

    return write_bytes_atomic(path, encode_face(image, quality))


def write_png(image: np.ndarray, path) -> None:
    """An RGB image as PNG, atomically."""
    from core.files import write_bytes_atomic

    ok, data = cv2.imencode(".png", cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
    if not ok:
        raise ValueError(f"{path}: the image could not be encoded as PNG")
    write_bytes_atomic(path, data.tobytes())
