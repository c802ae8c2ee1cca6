"""The human asset pack: characters as meshes, rotated to face +x.

    from pipelines.assets.humans import HumanPack
    pack = HumanPack("../shared/assets/humans")
    human = pack.load(1)        # meshes in the world frame, facing +x, feet at z = 0
    human.face_center, human.face_mask.vert

Each character's facing is estimated from the data (eye centre minus head centre,
horizontal), so head yaw in the pack (-19 to +46 degrees) does not matter.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import zipfile
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from core.errors import UserError
from pipelines.assets.occluder import Occluder

# Draw order of the pack README: later parts are drawn over earlier ones.
DRAW_ORDER = ("body", "clothes", "shoe", "eye", "eyebrows", "eyelashes", "hair", "glasses")
ALPHA_RGBA = 0.99  # material alpha < 0.995 makes MuJoCo honour texture alpha


class HumanPackError(UserError):
    """The human pack is missing or malformed (the message names the path and the fix)."""


@dataclass(frozen=True)
class MeshPart:
    name: str
    kind: str
    vert: np.ndarray  # (N, 3) float32, world frame
    normal: np.ndarray  # (N, 3) float32
    uv: np.ndarray  # (N, 2) float32, MuJoCo convention (v flipped)
    face: np.ndarray  # (F, 3) int32
    texture: Path | None
    alpha: bool
    rgba: tuple[float, float, float, float]


@dataclass(frozen=True)
class Human:
    human_id: int
    parts: tuple[MeshPart, ...]
    yaw_deg: float  # rotation about z applied to the pack's coordinates
    face_center: np.ndarray  # (3,) world
    face_mask: MeshPart  # skin triangles of the face region (+ eyes), for ground-truth occlusion
    face_height: float  # chin to brow (m), for projecting the expected face size


def as_occluder(human: Human):
    """The human as an occluder (over-the-shoulder scenario): its textured parts in its own frame."""
    return Occluder(f"human_{human.human_id:02d}", "person", "human pack", "see the humans' licence",
                    f"human_{human.human_id:02d}", 0.5, human.parts)


PACK_LICENSE = ("research-only: MakeHuman characters from the thesis author's public repository (no licence file); "
                "most assets CC0, some community assets unverifiable (docs/humans.md)")


class HumanPack:
    source = "pack"
    license = PACK_LICENSE
    publishable = False
    skip_undetected = False  # a pack's human without a detected gallery view is an error, not left out

    def ensure(self, progress=None) -> "HumanPack":
        """Nothing to make: a pack is read as it is (generated humans make theirs here)."""
        return self

    def __init__(self, root: str | Path):
        self.root = Path(root)
        self._hashes: dict[int, str] = {}
        if not self.root.is_dir():
            raise HumanPackError(
                f"human pack not found at {str(self.root)!r}; set assets.humans in the config or "
                f"ACTIVEFACE_HUMANS to the folder holding human_XX/meta.json (e.g. ../shared/assets/humans)"
            )
        folders: dict[int, list[str]] = {}
        for p in sorted(self.root.iterdir()):
            if (m := re.fullmatch(r"human_(\d+)", p.name)) and (p / "meta.json").is_file():
                folders.setdefault(int(m.group(1)), []).append(p.name)
        twice = {h: names for h, names in folders.items() if len(names) > 1}
        if twice:
            human, names = next(iter(twice.items()))
            raise HumanPackError(f"{self.root}: folders {names} both hold human {human} (listed twice); keep one of them")
        self.ids = sorted(folders)
        if not self.ids:
            raise HumanPackError(f"human pack at {str(self.root)!r} holds no human_XX/meta.json folders; point assets.humans at the pack")

    def meta(self, human_id: int) -> dict:
        path = self.root / f"human_{human_id:02d}" / "meta.json"
        try:
            meta = json.loads(path.read_text())
            meta["shapes"], meta["eye_center"]
        except KeyError as exc:
            raise HumanPackError(f"{path}: incomplete character metadata, lacks key {exc}; restore the human pack") from exc
        except (OSError, ValueError) as exc:  # JSONDecodeError included
            raise HumanPackError(f"{path}: unreadable character metadata ({exc}); restore the human pack") from exc
        return meta

    def human_hash(self, human_id: int) -> str:
        """sha256 over the character's metadata, mesh files and textures (computed once per pack object)."""
        if human_id in self._hashes:
            return self._hashes[human_id]
        folder = self.root / f"human_{human_id:02d}"
        meta = self.meta(human_id)
        digest = hashlib.sha256((folder / "meta.json").read_bytes())
        for shape in meta["shapes"]:
            for name in (shape["file"], shape.get("texture")):
                if not name:
                    continue
                try:
                    digest.update((folder / name).resolve().read_bytes())
                except OSError as exc:
                    raise HumanPackError(f"{folder / name}: missing or unreadable ({exc.strerror}), but meta.json lists it; restore the human pack") from exc
        self._hashes[human_id] = digest.hexdigest()
        return self._hashes[human_id]

    @cached_property
    def pack_hash(self) -> str:
        digest = hashlib.sha256()
        for human_id in self.ids:
            digest.update(f"{human_id}:{self.human_hash(human_id)};".encode())
        return digest.hexdigest()

    def load(self, human_id: int) -> Human:
        if human_id not in self.ids:
            raise HumanPackError(f"human {human_id} is not in the pack at {self.root}; available: {self.ids}")
        folder = self.root / f"human_{human_id:02d}"
        meta = self.meta(human_id)
        raw = []
        for shape in meta["shapes"]:
            try:
                vert, normal, uv, face = self._part_arrays(folder, shape)
            except (OSError, KeyError, ValueError, IndexError, zipfile.BadZipFile) as exc:
                raise HumanPackError(f"{folder / shape['file']}: unreadable mesh part ({exc}); restore the human pack") from exc
            problem = _mesh_problem(vert, normal, uv, face)
            if problem:
                raise HumanPackError(f"{folder / shape['file']}: {problem}; restore the human pack")
            raw.append((shape, vert.astype(np.float32), normal.astype(np.float32), uv.astype(np.float32), face.astype(np.int32)))
        eye = np.asarray(meta["eye_center"], dtype=np.float64)
        body = next((r for r in raw if r[0]["kind"] == "body"), None)
        if body is None:
            raise HumanPackError(f"{folder}: no body part in meta.json; restore the human pack")
        yaw = facing_yaw(body[1], eye)
        rot = _rot_z(-yaw)
        parts = []
        for shape, vert, normal, uv, face in sorted(raw, key=lambda r: _draw_rank(r[0]["kind"])):
            uv = uv.copy()
            uv[:, 1] = 1.0 - uv[:, 1]
            alpha = bool(shape.get("tex_alpha"))
            texture = (folder / shape["texture"]).resolve() if shape.get("texture") else None
            rgba = (*[float(c) for c in shape.get("baseColor", (1, 1, 1))], ALPHA_RGBA if alpha else 1.0)
            parts.append(MeshPart(shape["name"], shape["kind"], _rotate(vert, rot), _rotate(normal, rot), uv, face, texture, alpha, rgba))
        eye_w = (rot @ eye).astype(np.float32)
        mask, height = _face_region(parts, eye_w, float(meta.get("eye_span", [0, 0.1, 0])[1]))
        lo, hi = mask.vert.min(axis=0), mask.vert.max(axis=0)
        center = np.array([hi[0], (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2], dtype=np.float32)
        return Human(human_id, tuple(parts), math.degrees(-yaw), center, mask, height)


    def _part_arrays(self, folder: Path, shape: dict) -> tuple[np.ndarray, ...]:
        """vert, normal, uv, face of a part; a part naming a shared `topology` file holds positions only
        (generated humans: one topology for all, normals computed here)."""
        arrays = np.load(folder / shape["file"])
        if "topology" not in shape:
            return tuple(arrays[k] for k in ("vert", "normal", "uv", "face"))
        topology = self._topology(folder / shape["topology"])
        positions, index = arrays["vert"], topology["position_index"]
        if index.max(initial=-1) >= len(positions):
            raise ValueError(f"topology indexes {index.max() + 1} positions, the part has {len(positions)}")
        normals = smooth_normals(positions.astype(np.float64), index[topology["face"]])
        return positions[index], normals[index].astype(np.float32), topology["uv"], topology["face"]

    def _topology(self, path: Path) -> dict[str, np.ndarray]:
        cache = self.__dict__.setdefault("_topologies", {})
        key = str(path.resolve())
        if key not in cache:
            with np.load(path) as arrays:
                cache[key] = {k: arrays[k] for k in ("position_index", "uv", "face")}
        return cache[key]


def smooth_normals(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals of `points` (P, 3) for triangles (F, 3) indexing them."""
    a, b, c = (points[triangles[:, k]] for k in range(3))
    cross = np.cross(b - a, c - a)
    normals = np.zeros_like(points, dtype=np.float64)
    for k in range(3):
        np.add.at(normals, triangles[:, k], cross)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return np.where(length > 0, normals / np.maximum(length, 1e-12), [0.0, 0.0, 1.0])


def _mesh_problem(vert: np.ndarray, normal: np.ndarray, uv: np.ndarray, face: np.ndarray) -> str | None:
    """What is wrong with a mesh part's arrays, or None."""
    n = len(vert)
    for name, array, width in (("vert", vert, 3), ("normal", normal, 3), ("uv", uv, 2)):
        if array.ndim != 2 or array.shape[1] != width or len(array) != n:
            return f"{name} has shape {array.shape}, expected ({n}, {width})"
        if not np.issubdtype(array.dtype, np.floating) or not np.isfinite(array).all():
            return f"{name} holds values that are not finite numbers (NaN or infinity)"
    if face.ndim != 2 or face.shape[1] != 3 or not np.issubdtype(face.dtype, np.integer):
        return f"face has shape {face.shape} and type {face.dtype}, expected (M, 3) integers"
    if len(face) and (face.min() < 0 or face.max() >= n):
        return f"face index out of range: [{face.min()}, {face.max()}] for {n} vertices"
    return None


def facing_yaw(body_vert: np.ndarray, eye_center: np.ndarray) -> float:
    """Yaw (rad) of the horizontal direction from the head centre to the eye centre."""
    near = np.linalg.norm(body_vert[:, :2] - eye_center[:2], axis=1) < 0.15
    head = body_vert[near & (np.abs(body_vert[:, 2] - eye_center[2]) < 0.1)]
    if len(head) < 50:
        raise HumanPackError("cannot find the head vertices around eye_center; is meta.json eye_center in metres?")
    direction = eye_center[:2] - head[:, :2].mean(axis=0)  # the mean rotates with the mesh, a bbox would not
    return math.atan2(direction[1], direction[0])


def _face_region(parts: list[MeshPart], eye: np.ndarray, eye_span: float) -> tuple[MeshPart, float]:
    """Body triangles of the face (brow to chin, cheek to cheek, front half) plus the eyes."""
    span = eye_span if 0.05 < eye_span < 0.2 else 0.1
    top, bottom, half_width = eye[2] + 0.45 * span, eye[2] - 1.25 * span, 0.75 * span
    verts, faces, offset = [], [], 0
    for part in parts:
        if part.kind not in ("body", "eye"):
            continue
        v = part.vert
        inside = (v[:, 2] < top) & (v[:, 2] > bottom) & (np.abs(v[:, 1] - eye[1]) < half_width) & (v[:, 0] > eye[0] - 0.05)
        keep = inside[part.face].all(axis=1) if part.kind == "body" else np.ones(len(part.face), bool)
        tri = part.face[keep]
        used = np.unique(tri)
        remap = np.full(len(v), -1, np.int64)
        remap[used] = np.arange(len(used)) + offset
        verts.append(v[used])
        faces.append(remap[tri])
        offset += len(used)
    vert = np.concatenate(verts).astype(np.float32)
    face = np.concatenate(faces).astype(np.int32)
    mask = MeshPart("face_mask", "face_mask", vert, np.zeros_like(vert), np.zeros((len(vert), 2), np.float32), face, None, False, (1, 0, 1, 1))
    return mask, float(top - bottom)


def _draw_rank(kind: str) -> int:
    return DRAW_ORDER.index(kind) if kind in DRAW_ORDER else len(DRAW_ORDER)


def _rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _rotate(points: np.ndarray, rot: np.ndarray) -> np.ndarray:
    return (points.astype(np.float64) @ rot.T).astype(np.float32)
