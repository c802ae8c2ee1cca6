"""One look through the drone camera: render, measure occlusion, detect and embed the face.

    from pipelines.observe import Observer
    observer = Observer(renderer, backend, config.camera, config.face)
    view = observer.look(scene, human)     # View with frame, detection, embedding, occlusion, timings

Shared by the sweep, the gallery and the closed-loop evaluator, so that every stage
sees faces the same way.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from pipelines.config import CameraSection, FaceSection
from pipelines.face import Detection, FaceBackend
from pipelines.humans import Human
from pipelines.render import Frame, Renderer
from pipelines.scene import Scene, project


@dataclass
class View:
    frame: Frame
    detection: Detection | None
    embedding: np.ndarray | None
    occlusion: float
    face_pixels: int
    timings: dict[str, float] = field(default_factory=dict)


class Observer:
    def __init__(self, renderer: Renderer, backend: FaceBackend, camera: CameraSection, face: FaceSection):
        self.renderer, self.backend, self.camera, self.face = renderer, backend, camera, face

    def roi(self, scene: Scene, human: Human) -> tuple[tuple[int, int, int, int], tuple[float, float]] | None:
        """Detection window around the projected face centre, or None if it is behind the camera."""
        cx, cy, depth = project(scene, human.face_center, self.camera.fovy, self.camera.width, self.camera.height)
        if depth <= 0:
            return None
        focal = (self.camera.height / 2.0) / np.tan(np.radians(self.camera.fovy) / 2.0)
        half = 0.5 * self.face.roi_scale * human.face_height * focal / depth
        x0, y0 = max(0, int(cx - half)), max(0, int(cy - half))
        x1, y1 = min(self.camera.width, int(cx + half)), min(self.camera.height, int(cy + half))
        if x1 - x0 < 8 or y1 - y0 < 8:
            return None
        return (x0, y0, x1, y1), (cx, cy)

    def look(self, scene: Scene, human: Human, embed: bool = True, occlusion: bool = True) -> View:
        timings = {}
        start = time.perf_counter()
        frame = self.renderer.render()
        timings["render"] = time.perf_counter() - start
        occ, pixels = 0.0, 0
        if occlusion:
            start = time.perf_counter()
            occ, pixels = self.renderer.face_occlusion()
            timings["occlusion"] = time.perf_counter() - start
        start = time.perf_counter()
        window = self.roi(scene, human)
        detection = None if window is None else self.backend.detect(frame.rgb, roi=window[0], expected=window[1])
        timings["detect"] = time.perf_counter() - start
        vector = None
        if detection is not None and embed:
            start = time.perf_counter()
            vector = self.backend.embed(frame.rgb, detection)
            timings["embed"] = time.perf_counter() - start
        return View(frame, detection, vector, occ, pixels, timings)
