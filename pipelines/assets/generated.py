"""Generated human identities: anny meshes with painted skin, eyes, brows, lips and hair, in the pack format.

    from pipelines.assets.generated import GeneratedHumans
    humans = GeneratedHumans(cache / "humans", HumanSection(count=40, seed=0))
    humans.ensure()                 # generates what the cache lacks (deterministic, byte for byte)
    human = humans.load(1)          # a Human, exactly as HumanPack gives it

anny (PyPI; code Apache-2.0, data CC0: MakeHuman's base mesh and blend shapes in its wheel)
gives the body: 6 phenotype parameters and 119 local face changes (nose, mouth, eyes,
brows, chin, cheeks, forehead, ears), drawn from `humans.seed` and the identity number
with the distributions below (docs/humans.md). The arms are lowered from anny's A-pose.
The texture is painted in anny's UV layout: a skin tone with low-frequency blotches,
lips, brows, hair (or none), sclera, iris and pupil on the eyeballs, lash lines, a shirt and
trousers, then shaded by the hollows of the face and a key light (MuJoCo draws neither).
Regions and shading are found once on the mean body (which UV texel lies where in 3-D) and cached.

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
import tempfile
import zipfile
from functools import cached_property
from pathlib import Path

import numpy as np

from core.errors import UserError
from core.files import json_text, write_bytes_atomic
from pipelines.assets.humans import HumanPack
from pipelines.assets.pool import npz_bytes
from pipelines.sections import HumanSection

GENERATOR_VERSION = 2  # bump when a change here changes the meshes or textures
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
# Texel regions of the painted texture
REGIONS = ("none", "skin", "lips", "brow", "hair", "sclera", "iris", "pupil", "cavity", "shirt", "trousers", "lash", "lid")
# Baked shading: skin in a hollow (eye sockets, beside the nose, under the lip) is darkened by its
# depth below the mean of the surface around it, at these radii (metres); MuJoCo draws no ambient occlusion.
SHADE_RADII = (0.005, 0.012, 0.025)
SHADE_STRENGTH, SHADE_FLOOR = 2.0, 0.45
# and lit by a key light from the front and above (pack frame: x forward, z up): the skin keeps
# KEY_AMBIENT of its colour where it faces away, all of it where it faces the light
KEY_LIGHT, KEY_AMBIENT = (1.0, 0.0, 1.0), 0.55
LASH_MM, LID_MM = 2.5, 1.5  # painted bands along the upper and lower rims of the eye openings
SEGMENT_LABELS = {"eye_front": ("eye_front.L", "eye_front.R"), "eye_back": ("eye_back.L", "eye_back.R"),
                  "cavity": ("eye_cavity.L", "eye_cavity.R", "mouth_cavity", "tongue"), "head": ("head",),
                  "bare": ("hand.L", "hand.R", "foot.L", "foot.R")}
BATCH = 25  # identities per anny forward pass


class AnnyMissing(UserError):
    """anny is not installed."""


def _anny():
    try:
        import anny
    except ImportError as exc:
        raise AnnyMissing(f"generated humans need the anny package ({exc}); run `make setup` "
                          "(or pip install anny), or set assets.humans to a human pack folder") from exc
    return anny


def section_recipe(section: HumanSection) -> dict:
    """What defines the identities: the section (count aside), anny's and this generator's versions."""
    recipe = dataclasses.asdict(section)
    recipe.pop("count")
    return {"generator": GENERATOR_VERSION, "anny": ANNY_VERSION, "section": recipe}


def recipe_hash(section: HumanSection) -> str:
    return hashlib.sha256(json.dumps(section_recipe(section), sort_keys=True).encode()).hexdigest()


def identity_parameters(section: HumanSection, human_id: int, face_labels: list[str]) -> dict:
    """The random draws of one identity: stream [seed, 7, id] of numpy's default generator."""
    rng = np.random.default_rng([section.seed, 7, human_id])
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


def rasterise(px: np.ndarray, face: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
    """(triangle of each texel or -1, barycentric weights (size, size, 3)) for triangles in texel coordinates."""
    texel = np.full((size, size), -1, np.int64)
    weights = np.zeros((size, size, 3), np.float64)
    a, b, c = px[face[:, 0]], px[face[:, 1]], px[face[:, 2]]
    low = np.clip(np.floor(np.minimum(np.minimum(a, b), c)), 0, size - 1).astype(np.int64)
    high = np.clip(np.ceil(np.maximum(np.maximum(a, b), c)), 0, size - 1).astype(np.int64)
    det = (b[:, 1] - c[:, 1]) * (a[:, 0] - c[:, 0]) + (c[:, 0] - b[:, 0]) * (a[:, 1] - c[:, 1])
    extent = (high - low).max(axis=1) + 1
    for width in np.unique(extent):  # triangles of one bounding-box width at once
        rows = np.flatnonzero((extent == width) & (np.abs(det) > 1e-12))
        if len(rows) == 0:
            continue
        offset = np.arange(width)
        gx = (low[rows, 0, None, None] + offset[None, None, :]).repeat(width, axis=1)
        gy = (low[rows, 1, None, None] + offset[None, :, None]).repeat(width, axis=2)
        ta, tb, tc, d = a[rows, :, None, None], b[rows, :, None, None], c[rows, :, None, None], det[rows, None, None]
        wa = ((tb[:, 1] - tc[:, 1]) * (gx - tc[:, 0]) + (tc[:, 0] - tb[:, 0]) * (gy - tc[:, 1])) / d
        wb = ((tc[:, 1] - ta[:, 1]) * (gx - tc[:, 0]) + (ta[:, 0] - tc[:, 0]) * (gy - tc[:, 1])) / d
        wc = 1.0 - wa - wb
        inside = (wa >= -0.02) & (wb >= -0.02) & (wc >= -0.02) & (gx < size) & (gy < size)  # a hair over: no cracks
        t, _, _ = np.nonzero(inside)
        ys, xs = gy[inside], gx[inside]
        texel[ys, xs] = rows[t]
        weights[ys, xs] = np.stack([wa[inside], wb[inside], wc[inside]], axis=1)
    return texel, weights


def skin_surface(position_index: np.ndarray, face: np.ndarray, segments: dict[str, np.ndarray]) -> np.ndarray:
    """anny-vertex triangles of the skin: without eyeballs, mouth cavity and tongue."""
    return position_index[face][~(segments["eye_L"] | segments["eye_R"] | segments["cavity"])]


def vertex_normals(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    normals = np.zeros_like(points, dtype=np.float64)
    a, b, c = (points[triangles[:, k]].astype(np.float64) for k in range(3))
    for k in range(3):
        np.add.at(normals, triangles[:, k], np.cross(b - a, c - a))
    return normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)


def vertex_shade(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Per vertex: the baked shade of the skin (1 = as painted), from its hollows and the key light."""
    light = np.array(KEY_LIGHT) / np.linalg.norm(KEY_LIGHT)
    lit = KEY_AMBIENT + (1 - KEY_AMBIENT) * np.clip(vertex_normals(points, triangles) @ light, 0, 1)
    return np.clip(1 - SHADE_STRENGTH * vertex_cavity(points, triangles), SHADE_FLOOR, 1) * lit


def vertex_cavity(points: np.ndarray, triangles: np.ndarray, radii: tuple[float, ...] = SHADE_RADII) -> np.ndarray:
    """Per vertex of the head's skin: how far it lies below the mean of the skin within each radius, along
    its outward normal, over the radius, clipped at 0 and averaged over the radii (0 elsewhere)."""
    from scipy.spatial import cKDTree

    points = points.astype(np.float64)
    normals = vertex_normals(points, triangles)
    skin = np.unique(triangles)
    head = skin[points[skin, 2] > np.percentile(points[:, 2], 88)]  # above the shoulders
    tree = cKDTree(points[head])
    cavity = np.zeros(len(points))
    for radius in radii:
        around = np.array([points[head[i]].mean(axis=0) for i in tree.query_ball_point(points[head], radius)])
        depth = np.einsum("ij,ij->i", around - points[head], normals[head]) / radius
        cavity[head] += np.clip(depth, 0, None) / len(radii)
    return cavity


def eye_rims(points: np.ndarray, triangles: np.ndarray, eyes: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(upper, lower) rim points of the eye openings: the skin's open edges within 2 cm of an eyeball."""
    edges = np.sort(np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]]), axis=1)
    unique, count = np.unique(edges, axis=0, return_counts=True)
    open_vertices = np.unique(unique[count == 1])
    upper, lower = [], []
    for eye in eyes.values():
        rim = points[open_vertices[np.linalg.norm(points[open_vertices] - eye, axis=1) < 0.02]]
        if len(rim):
            above = rim[:, 2] > rim[:, 2].mean()
            upper.append(rim[above])
            lower.append(rim[~above])
    empty = np.zeros((0, 3))
    return (np.concatenate(upper) if upper else empty), (np.concatenate(lower) if lower else empty)


def paint_regions(template: np.ndarray, uv: np.ndarray, face: np.ndarray, position_index: np.ndarray,
                  segments: dict[str, np.ndarray], eyes: dict[str, np.ndarray],
                  size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(regions (size, size) uint8 of REGIONS, 3-D position of each texel on the template body, shade
    (size, size) float32: the baked darkening of hollows, 1 = none).

    The regions that do not vary between identities are painted here: skin, clothes, cavities, lips,
    sclera, iris and pupil (by the angle from each eyeball's forward axis), lashes and lower lids."""
    points = template[position_index]
    px = np.stack([uv[:, 0] * size - 0.5, (1.0 - uv[:, 1]) * size - 0.5], axis=1)
    texel, weights = rasterise(px, face, size)
    covered = texel >= 0
    tri = np.where(covered, texel, 0)
    position = np.einsum("hwk,hwkd->hwd", weights, points[face[tri]]).astype(np.float32)
    position[~covered] = 0
    skin_triangles = skin_surface(position_index, face, segments)
    vertex = vertex_shade(template, skin_triangles)[position_index]
    shade = np.where(covered, np.einsum("hwk,hwk->hw", weights, vertex[face[tri]]), 1).astype(np.float32)
    regions = np.zeros((size, size), np.uint8)
    regions[covered] = REGIONS.index("skin")
    z = position[..., 2]
    neck = template[position_index[np.unique(face[segments["head"]])], 2].min()
    hips = np.percentile(template[:, 2], 47)  # about the crotch
    body = covered & ~segments["head"][tri] & ~segments["bare"][tri]
    regions[body & (z < neck - 0.02) & (z > hips)] = REGIONS.index("shirt")
    regions[body & (z <= hips) & (z > 0.09)] = REGIONS.index("trousers")
    regions[covered & segments["cavity"][tri]] = REGIONS.index("cavity")
    sclera = covered & (segments["eye_back"][tri] | segments["eye_front"][tri])
    regions[sclera] = REGIONS.index("sclera")
    for eye in eyes.values():
        d = position - eye
        distance = np.linalg.norm(d, axis=-1)
        angle = np.arccos(np.clip(d[..., 0] / np.maximum(distance, 1e-9), -1, 1))
        near = sclera & (distance < 0.02)
        regions[near & (angle < 0.50)] = REGIONS.index("iris")
        regions[near & (angle < 0.19)] = REGIONS.index("pupil")
    # lips: an ellipse around the mouth opening (the front of the mouth cavity)
    mouth = template[position_index[np.unique(face[segments["cavity"]])]]
    eye_z = (eyes["L"][2] + eyes["R"][2]) / 2
    mouth = mouth[(mouth[:, 2] < eye_z - 0.03) & (np.abs(mouth[:, 1]) < 0.03)]
    if len(mouth):
        m = mouth[mouth[:, 0] > mouth[:, 0].max() - 0.006].mean(axis=0)
        y, x = position[..., 1], position[..., 0]
        lips = (regions == REGIONS.index("skin")) & (((y - m[1]) / 0.022) ** 2 + ((z - m[2]) / 0.009) ** 2 < 1) & (x > m[0] - 0.008)
        regions[lips] = REGIONS.index("lips")
    from scipy.spatial import cKDTree

    skin = np.flatnonzero(regions.ravel() == REGIONS.index("skin"))
    for rim, band, name in zip(eye_rims(template, skin_triangles, eyes), (LASH_MM, LID_MM), ("lash", "lid")):
        if len(rim):
            gap, _ = cKDTree(rim).query(position.reshape(-1, 3)[skin])
            regions.ravel()[skin[gap < band / 1000]] = REGIONS.index(name)
    return regions, position, shade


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


def paint_texture(generator: AnnyGenerator, identity: dict) -> np.ndarray:
    """The identity's texture (size, size, 3) uint8 in anny's UV layout."""
    from scipy.ndimage import gaussian_filter, zoom

    size, where = generator.regions.shape[0], generator.region_texels
    rng = np.random.default_rng(identity["texture_seed"])
    skin = np.array(identity["skin"])
    blotch = gaussian_filter(rng.normal(0, 1, (48, 48)), 1.0)  # blotches of about 1/24 of the texture
    blotch = zoom(blotch / max(blotch.std(), 1e-9), size / 48, order=1)[:size, :size]
    blotch = (1 + 0.05 * blotch + rng.normal(0, 0.012, (size, size))).reshape(-1)
    flat = skin * blotch[:, None]
    flat[where["lips"]] *= (0.82, 0.58, 0.58)
    hair = np.array(identity["hair"])
    # brows and scalp hair move with each identity's draws: computed on the head's texels only
    head = generator.head_texels
    s, dz, depth, side_ear = head["s"], head["dz"], head["depth"], head["ear"]
    centre = 0.012 + identity["brow_height"] + 0.005 * np.sin(np.pi * np.clip(s * 1.2, 0, 1))
    thickness = identity["brow_thickness"] * (1 - 0.5 * np.clip(s, 0, 1))
    brow = head["front"] & (s >= 0) & (s <= 1) & (np.abs(dz - centre) < thickness / 2)
    flat[head["index"][brow]] = hair * 0.9 + 0.1 * skin
    if not identity["bald"]:  # above the hairline in front, lower at the sides and back, never the face or ears
        line = identity["hairline"] * (1 - depth) - 0.045 * depth
        scalp = (dz > line) & (dz > -0.06) & ~((depth > 0) & (depth < 1) & side_ear & (dz < 0.03))
        flat[head["index"][scalp]] = hair * rng.uniform(0.9, 1.1, (int(scalp.sum()), 1))
    flat[where["sclera"]] = (0.92, 0.89, 0.85)
    flat[where["iris"]] = np.array(identity["iris"]) * (0.8 + 0.4 * rng.uniform(size=(len(where["iris"]), 1)))
    flat[where["pupil"]] = (0.03, 0.03, 0.03)
    flat[where["cavity"]] = (0.30, 0.10, 0.10)
    flat[where["lash"]] = hair * 0.35 + 0.02
    flat[where["lid"]] *= 0.7
    flat *= generator.shade.reshape(-1, 1)
    flat[where["shirt"]] = identity["shirt"]
    flat[where["trousers"]] = identity["trousers"]
    flat[where["none"]] = skin
    return (np.clip(flat, 0, 1) * 255 + 0.5).astype(np.uint8).reshape(size, size, 3)


def head_texels(regions: np.ndarray, position: np.ndarray, eyes: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Skin texels of the head with what brows and hair are drawn from: the arch coordinate `s` from the
    nose (0) to the temple (1), the height above the eyes `dz`, the depth from the forehead (0) to behind
    the ears (1), near an ear, and facing forward."""
    eye_l, eye_r = eyes["L"], eyes["R"]
    eye_z, eye_x, eye_y = (eye_l[2] + eye_r[2]) / 2, (eye_l[0] + eye_r[0]) / 2, abs(eye_l[1] - eye_r[1]) / 2
    flat = position.reshape(-1, 3)
    x, y, z = flat[:, 0], flat[:, 1], flat[:, 2]
    index = np.flatnonzero((regions.ravel() == REGIONS.index("skin")) & (z > eye_z - 0.16) & (z < eye_z + 0.2) & (np.abs(y) < 0.12))
    x, y, z = x[index], y[index], z[index]
    return {"index": index, "s": (np.abs(y) - 0.007) / (eye_y + 0.024 - 0.007), "dz": z - eye_z,
            "depth": np.clip((eye_x - x - 0.03) / 0.08, 0, 1), "ear": np.abs(np.abs(y) - 0.075) < 0.02,
            "front": x > eye_x - 0.035}


def warm() -> float:
    """Build anny's model once (minutes the first time on 2 cores, then anny's cache in ~/.cache/anny); seconds taken."""
    import time

    start = time.perf_counter()
    _anny().Anny(local_changes="all")
    return time.perf_counter() - start

