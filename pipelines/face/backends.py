"""Face backends: detect a face and embed it. Default: dlib HOG + 5-point alignment + ResNet.

    from pipelines.face.backends import get_backend
    backend = get_backend("dlib", upsample=0)        # or backend_for(config.face)
    detection = backend.detect(rgb, roi=(x0, y0, x1, y1), expected=(cx, cy))
    vector = backend.embed(rgb, detection)           # (128,) float32
    vectors = backend.embed_chips(np.stack([backend.chip(rgb, d) for d in detections]))  # batched

The embedding network is dlib's ResNet either way; `runtime="torch"` (default) runs its
weights in PyTorch (pipelines/face/dlib_resnet.py, ~15x faster here), `runtime="dlib"` in dlib.

The model files ship inside the `face-recognition-models` wheel; they are found with
importlib (that package's own import needs pkg_resources) and hashed for provenance.
"""

from __future__ import annotations

import importlib.util
from contextlib import contextmanager
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Protocol

import numpy as np

from core.errors import UserError
from core.files import sha256_file
from core.registry import Registry

RUNTIMES = ("torch", "dlib")  # what runs the embedding network: its weights in PyTorch, or dlib itself
# A descriptor's last bits depend on the torch thread count (1 vs 2 threads: 1e-7). Sweep workers embed on one
# thread; the gallery, embedded in the parent process, on this many on every machine (it took the core count
# before, and the project's versions were made on 2 cores).
GALLERY_THREADS = 2


@dataclass(frozen=True)
class Detection:
    box: tuple[int, int, int, int]  # x0, y0, x1, y1 in pixels of the full image
    confidence: float
    landmarks: np.ndarray  # (5, 2) pixels

    def shifted(self, dx: int, dy: int) -> "Detection":
        """The same detection in an image whose origin lies at (-dx, -dy) of this one."""
        if dx == 0 and dy == 0:
            return self
        x0, y0, x1, y1 = self.box
        return Detection((x0 + dx, y0 + dy, x1 + dx, y1 + dy), self.confidence, self.landmarks + np.array([dx, dy], np.float32))


class FaceBackend(Protocol):
    name: str

    def detect(self, rgb: np.ndarray, roi: tuple[int, int, int, int] | None = None, expected: tuple[float, float] | None = None) -> Detection | None: ...

    def embed(self, rgb: np.ndarray, detection: Detection) -> np.ndarray: ...

    def chip(self, rgb: np.ndarray, detection: Detection) -> np.ndarray: ...

    def embed_chips(self, chips: np.ndarray) -> np.ndarray: ...

    def describe(self) -> dict: ...


class FaceModelError(UserError):
    """The packaged face models cannot be found (not a disk problem: a missing install)."""


@contextmanager
def embedding_threads(count: int):
    """Run the torch embedding network on `count` threads inside the block, whatever the process had."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(count)
    try:
        yield
    finally:
        torch.set_num_threads(before)


@cache
def model_dir() -> Path:
    spec = importlib.util.find_spec("face_recognition_models")
    if spec is None or spec.origin is None:
        raise FaceModelError("package face-recognition-models is not installed; run `make setup`")
    folder = Path(spec.origin).parent / "models"
    if not folder.is_dir():
        raise FaceModelError(f"{folder}: model folder missing from face-recognition-models; reinstall it (make setup)")
    return folder


class DlibBackend:
    name = "dlib"
    files = {"landmarks": "shape_predictor_5_face_landmarks.dat", "embedding": "dlib_face_recognition_resnet_model_v1.dat"}

    batch_size = 32  # chips per network call

    def __init__(self, upsample: int = 0, runtime: str = "torch"):
        import dlib

        if runtime not in RUNTIMES:
            raise UserError(f"unknown embedding runtime {runtime!r}; choose one of {list(RUNTIMES)}")
        self._dlib = dlib
        self.upsample, self.runtime = upsample, runtime
        self.detector = dlib.get_frontal_face_detector()
        self.shape_predictor = dlib.shape_predictor(str(model_dir() / self.files["landmarks"]))
        if runtime == "torch":
            from pipelines.face.dlib_resnet import load_dlib_resnet

            self.network = load_dlib_resnet(model_dir() / self.files["embedding"])
        else:
            self.encoder = dlib.face_recognition_model_v1(str(model_dir() / self.files["embedding"]))

    def detect(self, rgb, roi=None, expected=None):
        x0, y0 = 0, 0
        image = rgb
        if roi is not None:
            x0, y0, x1, y1 = roi
            image = np.ascontiguousarray(rgb[y0:y1, x0:x1])
            if image.shape[0] < 40 or image.shape[1] < 40:
                return None
        rects, scores, _ = self.detector.run(image, self.upsample, 0.0)
        if not rects:
            return None
        if expected is None:
            best = int(np.argmax(scores))
        else:  # the detection closest to where the target face should be
            ex, ey = expected[0] - x0, expected[1] - y0
            best = int(np.argmin([(r.center().x - ex) ** 2 + (r.center().y - ey) ** 2 for r in rects]))
        rect = rects[best]
        full = self._dlib.rectangle(rect.left() + x0, rect.top() + y0, rect.right() + x0, rect.bottom() + y0)
        shape = self.shape_predictor(rgb, full)
        landmarks = np.array([[p.x, p.y] for p in shape.parts()], dtype=np.float32)
        return Detection((full.left(), full.top(), full.right(), full.bottom()), float(scores[best]), landmarks)

    def chip(self, rgb, detection):
        """The aligned 150x150 chip dlib's compute_face_descriptor would extract (padding 0.25)."""
        from pipelines.face.dlib_resnet import CHIP_PADDING, CHIP_SIZE

        x0, y0, x1, y1 = detection.box
        points = [self._dlib.point(int(round(x)), int(round(y))) for x, y in detection.landmarks]
        shape = self._dlib.full_object_detection(self._dlib.rectangle(x0, y0, x1, y1), points)
        return self._dlib.get_face_chip(rgb, shape, size=CHIP_SIZE, padding=CHIP_PADDING)

    def embed(self, rgb, detection):
        return self.embed_chips(self.chip(rgb, detection)[None])[0]

    def embed_chips(self, chips):
        """(N, 150, 150, 3) uint8 chips -> (N, 128) float32."""
        if len(chips) == 0:
            return np.zeros((0, 128), dtype=np.float32)
        if self.runtime == "dlib":
            return np.asarray(self.encoder.compute_face_descriptor(list(chips)), dtype=np.float32)
        parts = [self.network.embed(chips[i:i + self.batch_size]) for i in range(0, len(chips), self.batch_size)]
        return np.concatenate(parts)

    def describe(self) -> dict:
        return {
            "name": self.name,
            "detector": "dlib HOG frontal_face_detector",
            "upsample": self.upsample,
            "alignment": "5-point shape predictor",
            "embedding": "dlib ResNet (128-d)",
            "embedding_runtime": self.runtime,
            "dlib_version": self._dlib.__version__,
            "models": model_hashes(),
        }


@cache
def model_hashes() -> dict[str, str]:
    return {name: sha256_file(model_dir() / fname) for name, fname in DlibBackend.files.items()}


BACKENDS: Registry[type] = Registry("face backend", {"dlib": DlibBackend})


def get_backend(name: str, **kwargs) -> FaceBackend:
    return BACKENDS[name](**kwargs)


def backend_for(face) -> FaceBackend:
    """The backend a config's [face] section asks for."""
    return get_backend(face.backend, upsample=face.upsample, runtime=face.runtime)
