"""One look through the drone camera: render, measure occlusion, detect and embed the face.

    from pipelines.face.observe import Observer
    observer = Observer(renderer, backend, config.camera, config.face)
    view = observer.look(scene, human)     # View with frame, detection, embedding, occlusion, timings

With `camera.window = "face"` (default) only a window around the projected face is
rendered (`camera.window_scale` face heights; pipelines/sim/render.py) and the detector runs
in the `face.roi_scale` window inside it; "full" renders the whole frame and detects in
the same window, for equivalence checks and debugging. Detections are in full-frame
pixels either way; `view.frame.local(box)` maps them into the rendered pixels.

Shared by the sweep, the gallery and the closed-loop evaluator, so that every stage
sees faces the same way.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from pipelines.assets.humans import Human
from pipelines.face.backends import Detection, FaceBackend
from pipelines.sections import CameraSection, FaceSection
from pipelines.sim.render import Frame, Renderer
from pipelines.sim.scene import Scene, focal_length, project
from schemas.samples import FAST_PNG_COMPRESSION, PNG_COMPRESSION, depth_millimetres, encode_depth, encode_face


@dataclass
class View:
    frame: Frame
    detection: Detection | None
    embedding: np.ndarray | None
    occlusion: float
    face_pixels: int
    timings: dict[str, float] = field(default_factory=dict)

# The segmentation passes draw a square this many face heights wide: the face mask reaches at most
# 0.53 face heights from the projected centre (benchmarks/results/window.json); where it touches the
# square's border anyway, Renderer.face_occlusion measures again in the full frame.
MASK_SCALE = 1.3
# The detector's box is at most this many projected face heights wide (benchmarks/results/window.json):
# the box an undetected view is cropped at, around the projected face centre.
FACE_BOX_SIZE = 1.2


class Observer:
    def __init__(self, renderer: Renderer, backend: FaceBackend, camera: CameraSection, face: FaceSection):
        self.renderer, self.backend, self.camera, self.face = renderer, backend, camera, face

    def box(self, scene: Scene, human: Human, scale: float) -> tuple[tuple[int, int, int, int], tuple[float, float]] | None:
        """A square `scale` projected face heights wide around the projected face centre (clipped to the
        frame), and that centre; None when the face is behind the camera or the box nearly empty."""
        cx, cy, depth = project(scene, human.face_center, self.camera.fovy, self.camera.width, self.camera.height)
        if depth <= 0:
            return None
        focal = focal_length(self.camera.fovy, self.camera.height)
        half = 0.5 * scale * human.face_height * focal / depth
        # corners on even pixels: a window drawn on the full frame's 2x2 pixel quads rasterises like it
        # (measured: ~20 instead of ~200 pixels differ by a grey level or two)
        x0, y0 = max(0, _even(cx - half)), max(0, _even(cy - half))
        x1, y1 = min(self.camera.width, _even(cx + half) + 2), min(self.camera.height, _even(cy + half) + 2)
        if x1 - x0 < 8 or y1 - y0 < 8:
            return None
        return (x0, y0, x1, y1), (cx, cy)

    def face_height(self, scene: Scene, human: Human) -> float | None:
        """The face's projected height in pixels (chin to brow), or None when it is behind the camera."""
        _, _, depth = project(scene, human.face_center, self.camera.fovy, self.camera.width, self.camera.height)
        return human.face_height * focal_length(self.camera.fovy, self.camera.height) / depth if depth > 0 else None

    def roi(self, scene: Scene, human: Human) -> tuple[tuple[int, int, int, int], tuple[float, float]] | None:
        """Detection window (face.roi_scale) around the projected face centre, or None."""
        return self.box(scene, human, self.face.roi_scale)

    def aim(self, scene: Scene, human: Human) -> tuple[tuple[int, int, int, int], tuple[float, float]] | None:
        """Point the renderer at the current view and return `roi()` (the detection window).

        With `camera.window = "face"` the renderer then draws only the render window around the
        face (the full frame when the face is out of view, so occlusion is still measured)."""
        window = self.roi(scene, human)
        render = self.box(scene, human, self.camera.window_scale) if window is not None and self.camera.window == "face" else None
        self.renderer.set_window(None if render is None else render[0])
        return window

    def look(self, scene: Scene, human: Human, embed: bool = True, occlusion: bool = True, depth: bool = True,
             depth_always: bool = False) -> View:
        """Render, detect, then (detected views only, or every view with `depth_always`) read depth, and embed;
        occlusion for every view."""
        timings = {}
        start = time.perf_counter()
        window = self.aim(scene, human)
        frame = self.renderer.render(depth=False)
        timings["render"] = time.perf_counter() - start
        start = time.perf_counter()
        detection = local = None  # in full-frame pixels / in the rendered pixels
        if window is not None:
            box, (cx, cy) = window
            ox, oy = frame.origin
            local = self.backend.detect(frame.rgb, roi=frame.local(box), expected=(cx - ox, cy - oy),
                                        face_height=self.face_height(scene, human))
            detection = None if local is None else local.shifted(ox, oy)
        timings["detect"] = time.perf_counter() - start
        by_depth = occlusion and self.face.occlusion == "depth"
        if (depth and (detection is not None or depth_always)) or by_depth:  # crops, depth occlusion; read before other passes
            start = time.perf_counter()
            frame = self.renderer.read_depth(frame)
            timings["render"] += time.perf_counter() - start
        occ, pixels = 0.0, 0
        if occlusion:
            start = time.perf_counter()
            mask = self.box(scene, human, MASK_SCALE) if self.camera.window == "face" else None
            occ, pixels = self.renderer.face_occlusion(None if mask is None else mask[0], frame if by_depth else None)
            timings["occlusion"] = time.perf_counter() - start
        vector = None
        if detection is not None and embed:
            start = time.perf_counter()
            vector = self.backend.embed(frame.rgb, local)
            timings["embed"] = time.perf_counter() - start
        return View(frame, detection, vector, occ, pixels, timings)

    def chip(self, view: View) -> np.ndarray:
        """The aligned embedding chip of a detected view, from the rendered pixels."""
        ox, oy = view.frame.origin
        return self.backend.chip(view.frame.rgb, view.detection.shifted(-ox, -oy))


def _even(value: float) -> int:
    """The even integer at or below `value`."""
    return int(np.floor(value / 2.0)) * 2


def crop_box(box: tuple[int, int, int, int], margin: float, height: int, width: int) -> tuple[float, float, float, float]:
    """The detector box grown by `margin` per side, then widened to the crop's aspect ratio."""
    x0, y0, x1, y1 = box
    cx, cy = (x0 + x1) / 2.0, (y0 + y1) / 2.0
    w, h = (x1 - x0) * (1 + 2 * margin), (y1 - y0) * (1 + 2 * margin)
    if h / w < height / width:
        h = w * height / width
    else:
        w = h * width / height
    return cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2


def crop_resize(image: np.ndarray, region: tuple[int, int, int, int], size: tuple[int, int], interpolation: int) -> np.ndarray:
    """image[y0:y1, x0:x1] (zeros where the region leaves the image) resized to size (width, height)."""
    x0, y0, x1, y1 = region
    height, width = image.shape[:2]
    pad = max(0, -x0, -y0, x1 - width, y1 - height)
    if pad:
        image = cv2.copyMakeBorder(image, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=0)
        x0, y0, x1, y1 = x0 + pad, y0 + pad, x1 + pad, y1 + pad
    return cv2.resize(image[y0:y1, x0:x1], size, interpolation=interpolation)


def crop_arrays(view: View, face: FaceSection) -> tuple[np.ndarray, np.ndarray]:
    """(RGB (H, W, 3) uint8, depth (H, W) uint16 mm) crops of a detected view, at face.crop_height x crop_width.

    RGB: area averaging when the crop shrinks, bilinear when it grows (within 3 grey levels, mean
    under 0.5, of the PIL bilinear resize used before; benchmarks/results/images.json). Depth:
    nearest neighbour with pixel-centre sampling, the same pixels as PIL's NEAREST."""
    region = view.frame.local(tuple(int(round(v)) for v in crop_box(view.detection.box, face.crop_margin, face.crop_height, face.crop_width)))
    size = (face.crop_width, face.crop_height)
    shrinks = region[2] - region[0] > face.crop_width
    rgb = crop_resize(view.frame.rgb, region, size, cv2.INTER_AREA if shrinks else cv2.INTER_LINEAR)
    return rgb, depth_millimetres(crop_resize(view.frame.depth, region, size, cv2.INTER_NEAREST_EXACT))


def encode_crops(view: View, face: FaceSection) -> tuple[bytes, bytes]:
    """face.jpg (RGB crop) and depth.png (16-bit millimetres, same crop; zlib level 4 with face.fast_png) of a detected view."""
    rgb, depth_mm = crop_arrays(view, face)
    return encode_face(rgb, face.jpeg_quality), encode_depth(depth_mm, FAST_PNG_COMPRESSION if face.fast_png else PNG_COMPRESSION)


def projected_crops(observer: Observer, scene: Scene, human: Human, view: View, face: FaceSection) -> tuple[bytes, bytes] | None:
    """face.jpg and depth.png cropped where the face projects (a detector-sized box around the projected
    centre) for a view without a detection; None when the face is behind the camera or off the frame.
    The view must hold depth (`look(..., depth_always=True)`)."""
    box = observer.box(scene, human, FACE_BOX_SIZE)
    if box is None or view.frame.depth is None:
        return None
    return encode_crops(replace(view, detection=Detection(box[0], 0.0, np.zeros((5, 2), np.float32))), face)
