"""Generated human identities: anny meshes with painted skin, eyes, brows, lips and hair, in the pack format.

    from pipelines.assets.generated import GeneratedHumans
    humans = GeneratedHumans(cache / "humans", HumanSection(count=40, seed=0))
    humans.ensure()                 # generates what the cache lacks (deterministic, byte for byte)
    human = humans.load(1)          # a Human, exactly as HumanPack gives it

anny (PyPI; code Apache-2.0, data CC0: MakeHuman's base mesh and blend shapes in its wheel)
gives the body: 6 phenotype parameters and 119 local face changes (nose, mouth, eyes,
brows, chin, cheeks, forehead, ears), drawn from `humans.seed` and the identity number
with the distributions below (docs/humans.md). The arms are lowered from anny's A-pose.
The texture is painted in anny's UV layout (pipelines/assets/paint.py): a skin tone with
low-frequency blotches, lips, brows, hair (or none), sclera, iris and pupil on the eyeballs,
lash lines, a shirt and trousers, then shaded by the hollows of the face and a key light
(MuJoCo draws neither). Regions and shading are found once on the mean body and cached.

Everything an identity depends on is in `recipe()`: the version id covers it, and the
cache folder is named by its hash. The count is not in the folder name, so a larger
count reuses the identities already made.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import shutil
import sys
import tempfile
import zipfile
from functools import cache, cached_property
from pathlib import Path

import numpy as np

from core.errors import UserError
from core.files import json_text, write_bytes_atomic
from core.seeds import HUMAN_SHAPE
from pipelines.assets.humans import HumanPack
from pipelines.assets.paint import REGIONS, head_texels, paint_regions, paint_texture
from pipelines.assets.pool import npz_bytes
from pipelines.sections import HumanSection

GENERATOR_VERSION = 2  # bump when a change here or in paint.py changes the meshes or textures
ANNY_VERSION = "0.6.2"
FACE_CHANGE_PREFIXES = ("nose", "mouth", "l-eye", "r-eye", "eyebrows", "chin", "l-cheek", "r-cheek", "forehead", "l-ear", "r-ear")
# Phenotypes (anny's [0, 1] scales): uniform in these ranges. Age 0.36-0.85 is about 18-70 years
# (MakeHuman: 0.1875 = 11, 0.5 = 25, 1 = 90 years).
PHENOTYPE_RANGES = {"gender": (0.0, 1.0), "age": (0.36, 0.85), "muscle": (0.3, 0.7), "weight": (0.3, 0.7),
                    "height": (0.2, 0.8), "proportions": (0.3, 0.7)}
ARM_DROP_DEG = 35.0  # rotation of each upper arm down from anny's A-pose: arms hang beside the body
# Skin tones (sRGB), light to dark; a tone is drawn between two neighbours.
SKIN_TONES = ((0.96, 0.80, 0.69), (0.90, 0.72, 0.58), (0.80, 0.60, 0.46), (0.66, 0.46, 0.32), (0.50, 0.33, 0.22), (0.34, 0.22, 0.15))
IRIS_COLOURS = ((0.30, 0.18, 0.09), (0.20, 0.12, 0.07), (0.42, 0.32, 0.16), (0.33, 0.40, 0.22), (0.30, 0.45, 0.62), (0.45, 0.50, 0.52))
IRIS_WEIGHTS = (0.35, 0.25, 0.12, 0.08, 0.12, 0.08)
HAIR_COLOURS = ((0.06, 0.05, 0.05), (0.16, 0.10, 0.07), (0.30, 0.19, 0.11), (0.55, 0.40, 0.22), (0.45, 0.20, 0.10), (0.55, 0.55, 0.55))
HAIR_WEIGHTS = (0.35, 0.25, 0.15, 0.1, 0.07, 0.08)
BALD_PROBABILITY = 0.15
CLOTH_COLOURS = ((0.15, 0.2, 0.35), (0.5, 0.1, 0.1), (0.2, 0.35, 0.2), (0.75, 0.75, 0.72), (0.1, 0.1, 0.1), (0.55, 0.45, 0.3),
                 (0.3, 0.3, 0.45), (0.7, 0.55, 0.2))
SEGMENT_LABELS = {"eye_front": ("eye_front.L", "eye_front.R"), "eye_back": ("eye_back.L", "eye_back.R"),
                  "cavity": ("eye_cavity.L", "eye_cavity.R", "mouth_cavity", "tongue"), "head": ("head",),
                  "bare": ("hand.L", "hand.R", "foot.L", "foot.R")}
BATCH = 25  # identities per anny forward pass


class AnnyMissing(UserError):
    """anny is not installed."""


def _anny():
    try:
        _quiet_warp()
        import anny
    except ImportError as exc:
        raise AnnyMissing(f"generated humans need the anny package ({exc}); run `make setup` "
                          "(or pip install anny), or set assets.humans to a human pack folder") from exc
    return anny


_WARP_DRIVER_WARNING = b"Warp CUDA warning: Could not find or load the NVIDIA CUDA driver"


@cache
def _quiet_warp() -> None:
    """NVIDIA Warp (anny's skinning) prints a greeting, its devices and every kernel load at INFO, and its native
    library warns on stderr that a CPU machine has no CUDA driver: noise to a user of this project. Its log level
    goes to WARNING, and that one native line is dropped while it initialises; anything else it writes still shows."""
    try:
        import warp
    except ImportError:
        return
    warp.config.log_level = warp.LOG_WARNING
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as caught:
        os.dup2(caught.fileno(), 2)
        try:
            warp.init()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            caught.seek(0)
            kept = [line for line in caught.read().splitlines(keepends=True) if not line.startswith(_WARP_DRIVER_WARNING)]
            if kept:
                os.write(2, b"".join(kept))


def section_recipe(section: HumanSection) -> dict:
    """What defines the identities: the section (count aside), anny's and this generator's versions."""
    recipe = dataclasses.asdict(section)
    recipe.pop("count")
    return {"generator": GENERATOR_VERSION, "anny": ANNY_VERSION, "section": recipe}


def recipe_hash(section: HumanSection) -> str:
    return hashlib.sha256(json.dumps(section_recipe(section), sort_keys=True).encode()).hexdigest()


def identity_parameters(section: HumanSection, human_id: int, face_labels: list[str]) -> dict:
    """The random draws of one identity: stream [seed, 7, id] of numpy's default generator."""
    rng = np.random.default_rng([section.seed, HUMAN_SHAPE, human_id])
    phenotypes = {name: float(rng.uniform(*span)) for name, span in PHENOTYPE_RANGES.items()}
    changes = np.clip(rng.normal(0.0, section.face_changes, len(face_labels)), -1.0, 1.0)
    tone = rng.uniform(0, len(SKIN_TONES) - 1)
    low, frac = int(tone), tone - int(tone)
    skin = (1 - frac) * np.array(SKIN_TONES[low]) + frac * np.array(SKIN_TONES[min(low + 1, len(SKIN_TONES) - 1)])
    hair = np.array(HAIR_COLOURS[rng.choice(len(HAIR_COLOURS), p=HAIR_WEIGHTS)]) * rng.uniform(0.85, 1.15)
    return {
        "phenotypes": phenotypes,
        "face_changes": {label: round(float(v), 6) for label, v in zip(face_labels, changes)},
        "skin": [round(float(c), 6) for c in skin],
        "iris": [round(float(c), 6) for c in np.array(IRIS_COLOURS[rng.choice(len(IRIS_COLOURS), p=IRIS_WEIGHTS)]) * rng.uniform(0.85, 1.15)],
        "hair": [round(float(c), 4) for c in np.clip(hair, 0, 1)],
        "bald": bool(rng.uniform() < BALD_PROBABILITY),
        "hairline": round(float(rng.uniform(0.040, 0.062)), 6),  # m above the eyes
        "brow_height": round(float(rng.uniform(-0.002, 0.003)), 6),
        "brow_thickness": round(float(rng.uniform(0.005, 0.009)), 6),
        "shirt": list(CLOTH_COLOURS[rng.integers(len(CLOTH_COLOURS))]),
        "trousers": list(CLOTH_COLOURS[rng.integers(len(CLOTH_COLOURS))]),
        "texture_seed": int(rng.integers(2**31)),
    }


def write_npz(path: Path, **arrays: np.ndarray) -> None:
    """The arrays as an .npz with fixed timestamps, written aside and renamed: the same arrays give the same bytes."""
    write_bytes_atomic(path, npz_bytes(arrays))


def _to_pack_frame(points: np.ndarray) -> np.ndarray:
    """anny (x: the body's left, -y: forward, z: up) to the pack's (x: forward, y: left, z: up)."""
    return np.stack([-points[..., 1], points[..., 0], points[..., 2]], axis=-1)


class AnnyGenerator:
    """anny's model with the face's local changes, the seam-split topology and the texel region map."""

    def __init__(self, texture_size: int):
        import roma
        import torch

        anny = _anny()
        self.torch = torch
        # "all" rather than the face's list: one model build (minutes the first time, then anny's cache)
        self.model = anny.Anny(local_changes="all")
        self.face_labels = [label for label in self.model.local_change_labels if label.startswith(FACE_CHANGE_PREFIXES)]
        faces = self.model.faces.cpu().numpy().astype(np.int64)
        tex_index = self.model.face_texture_coordinate_indices.cpu().numpy().astype(np.int64)
        corners = np.stack([faces.ravel(), tex_index.ravel()], axis=1)
        pairs, inverse = np.unique(corners, axis=0, return_inverse=True)
        self.position_index = pairs[:, 0].astype(np.int32)  # split vertex -> anny vertex
        self.uv = self.model.texture_coordinates.cpu().numpy()[pairs[:, 1]].astype(np.float32)
        self.face = inverse.reshape(-1, 3).astype(np.int32)
        self.segments = segments = self._segments()
        arm = math.radians(ARM_DROP_DEG)
        lower = {side: torch.eye(4, dtype=torch.float64)[None].clone() for side in ("L", "R")}
        for side, sign in (("L", 1.0), ("R", -1.0)):
            lower[side][0, :3, :3] = roma.rotvec_to_rotmat(torch.tensor([0.0, sign * arm, 0.0], dtype=torch.float64))
        self.pose = {f"upperarm01.{side}": lower[side] for side in lower}
        template = self.positions([{"phenotypes": {}, "face_changes": {}}])[0]
        # anny vertices of both eyeballs: meta.json's eye_center and eye_span are taken over them
        self.eye_vertices = {side: self.position_index[np.unique(self.face[segments[f"eye_{side}"]])] for side in ("L", "R")}
        self.eyes = {side: template[index].mean(axis=0) for side, index in self.eye_vertices.items()}
        self.regions, position, self.shade = self._regions(anny, template, segments, texture_size)
        self.head_texels = head_texels(self.regions, position, self.eyes)
        self.region_texels = {name: np.flatnonzero(self.regions.ravel() == k) for k, name in enumerate(REGIONS)}

    def _regions(self, anny, template, segments, size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """paint_regions, cached beside anny's model cache (it depends on nothing an identity draws)."""
        from anny.paths import get_anny_cache_path

        path = Path(get_anny_cache_path()) / f"activeface-regions-{ANNY_VERSION}-v{GENERATOR_VERSION}-{size}.npz"
        try:
            with np.load(path) as cached:
                return cached["regions"], cached["position"], cached["shade"]
        except (OSError, KeyError, ValueError, zipfile.BadZipFile):
            regions, position, shade = paint_regions(template, self.uv, self.face, self.position_index, segments, self.eyes, size)
        try:
            write_npz(path, regions=regions, position=position, shade=shade)
        except OSError:  # a read-only cache: paint again next time
            pass
        return regions, position, shade

    def _segments(self) -> dict[str, np.ndarray]:
        from anny.face_segmentation import get_face_segmentation_mask

        found = {name: get_face_segmentation_mask(self.model, list(labels)).cpu().numpy() for name, labels in SEGMENT_LABELS.items()}
        for side in ("L", "R"):
            found[f"eye_{side}"] = get_face_segmentation_mask(self.model, [f"eye_front.{side}", f"eye_back.{side}"]).cpu().numpy()
        return found

    def positions(self, identities: list[dict]) -> list[np.ndarray]:
        """Posed vertex positions (anny's vertices, pack frame, feet at z = 0) of each identity."""
        torch = self.torch
        n = len(identities)
        phen = {name: torch.tensor([i["phenotypes"].get(name, 0.5) for i in identities], dtype=torch.float64)
                for name in PHENOTYPE_RANGES}
        changes = {label: torch.tensor([i["face_changes"].get(label, 0.0) for i in identities], dtype=torch.float64)
                   for label in self.face_labels}
        pose = {bone: t.expand(n, 4, 4) for bone, t in self.pose.items()}
        with torch.no_grad():
            out = self.model(pose_parameters=pose, phenotype_kwargs=phen, local_changes_kwargs=changes)
        result = []
        for points in out["vertices"].cpu().numpy():
            points = _to_pack_frame(points)
            points[:, 2] -= points[:, 2].min()
            result.append(np.round(points, 5).astype(np.float32))  # 10 um: the same bytes across float round-off
        return result


GENERATED_LICENSE = (f"open: bodies from anny {ANNY_VERSION} (code Apache-2.0, MakeHuman data CC0), textures painted "
                     "by activeface (MIT); publishable")


class GeneratedHumans(HumanPack):
    """Identities 1..count generated from `section` into `cache_root/anny-<recipe hash>` (pack format)."""

    source = "anny"
    license = GENERATED_LICENSE
    publishable = True
    skip_undetected = True  # an identity without a detected gallery view is left out (info.json lists it)

    def __init__(self, cache_root: str | Path, section: HumanSection):
        self.section = section
        self.root = Path(cache_root) / f"anny-{recipe_hash(section)[:16]}"
        self._hashes = {}
        self.ids = list(range(1, section.count + 1))

    def human_hash(self, human_id: int) -> str:
        return hashlib.sha256(f"{recipe_hash(self.section)}:{human_id}".encode()).hexdigest()

    @cached_property
    def pack_hash(self) -> str:
        return hashlib.sha256(f"{recipe_hash(self.section)}:count={self.section.count}".encode()).hexdigest()

    def missing(self) -> list[int]:
        return [h for h in self.ids if not (self.root / f"human_{h:02d}" / "meta.json").is_file()]

    def ensure(self, progress=None) -> "GeneratedHumans":
        """Generate every identity the cache lacks; each appears whole (written aside, then renamed)."""
        todo = self.missing()
        if progress is not None:
            progress.update(len(self.ids) - len(todo))
        if not todo:
            return self
        self.root.mkdir(parents=True, exist_ok=True)
        generator = AnnyGenerator(self.section.texture_size)
        topology = self.root / "topology.npz"
        if not topology.is_file():
            write_npz(topology, position_index=generator.position_index, uv=generator.uv, face=generator.face)
        for start in range(0, len(todo), BATCH):
            batch = todo[start:start + BATCH]
            identities = [identity_parameters(self.section, h, generator.face_labels) for h in batch]
            for human_id, identity, points in zip(batch, identities, generator.positions(identities)):
                self._write_identity(human_id, identity, points, generator)
                if progress is not None:
                    progress.update(1)
        return self

    def _write_identity(self, human_id: int, identity: dict, points: np.ndarray, generator: AnnyGenerator) -> None:
        from PIL import Image

        folder = self.root / f"human_{human_id:02d}"
        staged = Path(tempfile.mkdtemp(prefix=f".human_{human_id:02d}-", dir=self.root))
        try:
            write_npz(staged / "0_body.npz", vert=points)
            texture = paint_texture(generator, identity)
            Image.fromarray(texture).save(staged / "skin.jpg", quality=92)
            eyes = points[np.concatenate(list(generator.eye_vertices.values()))]
            lo, hi = points.min(axis=0), points.max(axis=0)
            meta = {
                "human": human_id, "source": "anny", "recipe": section_recipe(self.section), "identity": identity,
                "shapes": [{"file": "0_body.npz", "name": "ANNY_BODY", "kind": "body", "topology": "../topology.npz",
                            "texture": "skin.jpg", "tex_alpha": False, "baseColor": [1.0, 1.0, 1.0]}],
                "bbox": [lo.round(4).tolist(), hi.round(4).tolist()],
                "eye_center": eyes.mean(axis=0).round(4).tolist(),
                "eye_span": (eyes.max(axis=0) - eyes.min(axis=0)).round(4).tolist(),
            }
            (staged / "meta.json").write_text(json_text(meta, indent=1))
            if folder.exists():  # a half-written folder of an interrupted run (meta.json is written last)
                shutil.rmtree(folder)
            os.replace(staged, folder)
        finally:
            shutil.rmtree(staged, ignore_errors=True)


def warm() -> float:
    """Build anny's model once (minutes the first time on 2 cores, then anny's cache in ~/.cache/anny); seconds taken."""
    import time

    start = time.perf_counter()
    _anny().Anny(local_changes="all")
    return time.perf_counter() - start

