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
DEVICES = ("cpu", "cuda")  # engine.device: where the sweep workers run the embedding network
PYRAMIDS = ("geometry", "all")  # face.pyramid: the detector levels that can hold the projected face, or every level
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

    def detect(self, rgb: np.ndarray, roi: tuple[int, int, int, int] | None = None, expected: tuple[float, float] | None = None,
               face_height: float | None = None) -> Detection | None: ...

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

    def __init__(self, upsample: int = 0, runtime: str = "torch", pyramid: str = "all", device: str = "cpu"):
        import dlib

        if runtime not in RUNTIMES:
            raise UserError(f"unknown embedding runtime {runtime!r}; choose one of {list(RUNTIMES)}")
        if pyramid not in PYRAMIDS:
            raise UserError(f"unknown detector pyramid {pyramid!r}; choose one of {list(PYRAMIDS)}")
        self._dlib = dlib
        self.upsample, self.runtime, self.pyramid = upsample, runtime, pyramid
        self.detector = dlib.get_frontal_face_detector()
        self._pyramid_down = dlib.pyramid_down(6)  # the detector's own pyramid: each level 5/6 of the one before
        self.shape_predictor = dlib.shape_predictor(str(model_dir() / self.files["landmarks"]))
        if runtime == "torch":
            from pipelines.face.dlib_resnet import load_dlib_resnet

            self.network = load_dlib_resnet(model_dir() / self.files["embedding"])
            if device != "cpu":
                self.network = _on_device(self.network, device)
        elif device != "cpu":
            raise UserError(f"engine.device = {device!r} needs face.runtime = \"torch\" (dlib's own runtime runs on the CPU)")
        else:
            self.encoder = dlib.face_recognition_model_v1(str(model_dir() / self.files["embedding"]))

    def detect(self, rgb, roi=None, expected=None, face_height=None):
        """The face in `rgb` (inside `roi`) nearest `expected`; with pyramid "geometry" and the projected
        `face_height` (pixels), only the pyramid levels whose box can hold that face are scanned, and the
        landmarks are found in the `roi` pixels alone."""
        x0, y0 = 0, 0
        image = rgb
        if roi is not None:
            x0, y0, x1, y1 = roi
            image = np.ascontiguousarray(rgb[y0:y1, x0:x1])
            if image.shape[0] < 40 or image.shape[1] < 40:
                return None
        if self.pyramid == "geometry" and face_height is not None and self.upsample == 0:
            rects, scores = self._scan_levels(image, *pyramid_levels(face_height))
        else:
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
        if self.pyramid == "geometry":  # landmarks from the detection window too: dlib copies only its pixels
            shape = self.shape_predictor(image, rect)
            landmarks = np.array([[p.x + x0, p.y + y0] for p in shape.parts()], dtype=np.float32)
        else:
            shape = self.shape_predictor(rgb, full)
            landmarks = np.array([[p.x, p.y] for p in shape.parts()], dtype=np.float32)
        return Detection((full.left(), full.top(), full.right(), full.bottom()), float(scores[best]), landmarks)

    def _scan_levels(self, image: np.ndarray, first: int, count: int) -> tuple[list, list]:
        """The detector over pyramid levels first .. first + count - 1 only: the image taken down `first` levels
        by the detector's own pyramid (so those levels' pixels are the ones it scans in a full run), then a
        detector that stops after `count` levels; boxes mapped back to `image`'s pixels."""
        for _ in range(first):
            if min(image.shape[:2]) * 5 // 6 < DETECTOR_WINDOW:
                return [], []
            image = self._pyramid_down(image)
        rects, scores, _ = capped_detector(count).run(image, 0, 0.0)
        if first:
            rects = [self._pyramid_down.rect_up(r, first) for r in rects]
        return list(rects), list(scores)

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


def backend_for(face, device: str = "cpu") -> FaceBackend:
    """The backend a config's [face] section asks for, its embedding network on `device` (engine.device)."""
    return get_backend(face.backend, upsample=face.upsample, runtime=face.runtime, pyramid=face.pyramid, device=device)


def _on_device(network, device: str):
    """A copy of the (shared, cached) network on `device`; a clear error where torch sees no such device."""
    import copy

    import torch

    if device == "cuda" and not torch.cuda.is_available():
        raise UserError("engine.device = \"cuda\": torch sees no CUDA device here; set engine.device = \"cpu\" (the default)")
    return copy.deepcopy(network).to(device)


# The frontal detector scans an 80 px window over a pyramid of 5/6 steps; its box is DETECTOR_BOX px wide at
# level 0 and 6/5 times wider at each level after (72, 86, 104, 125 px on the default version). Its box is
# 0.69-1.10 projected face heights wide (3,493 detected cells of the 1.0 default version v1.0.0-f70cbaae, every level
# scanned: benchmarks/results/data_versions.json), so BOX_RANGE, with a margin each side, keeps every level that can
# hold the face: 3 of the 4-5 a default detection window has.
DETECTOR_WINDOW, DETECTOR_BOX, PYRAMID_STEP = 80, 72.0, 6 / 5
BOX_RANGE = (0.6, 1.25)


def pyramid_levels(face_height: float) -> tuple[int, int]:
    """(first level, level count) of the detector pyramid whose box can hold a face `face_height` pixels high."""
    low, high = BOX_RANGE[0] * face_height, BOX_RANGE[1] * face_height
    levels = [k for k in range(24) if low <= DETECTOR_BOX * PYRAMID_STEP ** k <= high]
    if not levels:  # a face between two levels: the one nearest it
        nearest = min(range(24), key=lambda k: abs(np.log(DETECTOR_BOX * PYRAMID_STEP ** k / face_height)))
        levels = [nearest]
    return levels[0], len(levels)


# scan_fhog_pyramid's serialisation (dlib/image_processing/scan_fhog_pyramid.h): version, feature extractor, cell size,
# padding, window width and height, then max_pyramid_levels as a compact integer (1000 for the frontal detector)
_MAX_LEVELS_AT, _MAX_LEVELS_1000 = 16, bytes([2, 0xE8, 0x03])


@cache
def capped_detector(levels: int):
    """dlib's frontal face detector scanning at most `levels` pyramid levels: the same weights and features, its
    max_pyramid_levels set in its own serialisation (the Python API has no setter)."""
    import tempfile

    import dlib

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "frontal.svm"
        dlib.get_frontal_face_detector().save(str(path))
        data = path.read_bytes()
        if data[_MAX_LEVELS_AT:_MAX_LEVELS_AT + 3] != _MAX_LEVELS_1000 or not 0 < levels < 128:
            raise FaceModelError(f"dlib {dlib.__version__}: its frontal detector is not serialised as dlib 20 does; "
                                 "set face.pyramid = \"all\" or install the pinned dlib-bin (make setup)")
        path.write_bytes(data[:_MAX_LEVELS_AT] + bytes([1, levels]) + data[_MAX_LEVELS_AT + 3:])
        return dlib.fhog_object_detector(str(path))
