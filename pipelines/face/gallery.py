"""The gallery ("database"): 5 unoccluded views per human, embedded once and cached by hash.

    from pipelines.face.gallery import build_gallery
    gallery = build_gallery(pack, observer, gallery_settings(config))   # renders only humans missing from the cache
    gallery = render_gallery(pack, gallery_settings(config))          # the same with a GL context of its own
    gallery = render_gallery(pack, settings, workers=2)                # missing humans on 2 local processes
    match = gallery.match(vector, true_human=7)          # nearest id, distances, thesis score

Score = exp(-distance to the nearest gallery embedding) (docs/method.md §2).
Near-duplicate characters (mean same-view distance below a threshold) form one
identity; a match inside the group counts as correct.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Iterator
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from core.engines import process_map
from core.errors import UserError
from core.files import atomic_path
from pipelines.assets.humans import HumanPack
from pipelines.face.backends import GALLERY_THREADS, backend_for, embedding_threads
from pipelines.face.observe import Observer, View
from pipelines.sections import CameraSection, FaceSection, GallerySection, SplitSection
from pipelines.sim.render import Renderer
from pipelines.sim.scene import build_scene
from schemas.info import CODEBASE_VERSION

VIEWS = ("front", "above", "below", "left", "right")


class GalleryError(UserError, RuntimeError):
    """A gallery view could not be rendered or detected."""


@dataclass(frozen=True)
class GallerySettings:
    """What the gallery reads of a sweep's config (`pipelines.resolved.gallery_settings(config)` builds it)."""

    camera: CameraSection
    face: FaceSection
    gallery: GallerySection
    splits: SplitSection  # duplicate_distance and known_duplicates: which humans are one identity
    cache_dir: Path


@dataclass(frozen=True)
class Match:
    nearest_id: int
    distance: float
    score: float
    true_distance: float
    true_score: float
    correct: bool


@dataclass(frozen=True)
class Gallery:
    human_ids: np.ndarray  # (M,) human id of each embedding
    embeddings: np.ndarray  # (M, D)
    identity: dict[int, int]  # human id -> identity group id (smallest member)
    skipped: tuple[int, ...] = ()  # generated humans left out: a gallery view without a detection

    def match(self, vector: np.ndarray, true_human: int) -> Match:
        distances = np.linalg.norm(self.embeddings - vector[None, :], axis=1)
        best = int(np.argmin(distances))
        nearest = int(self.human_ids[best])
        group = self.identity[true_human]
        same = self.embedding_identity == group
        true_distance = float(distances[same].min())
        return Match(nearest, float(distances[best]), math.exp(-float(distances[best])), true_distance,
                     math.exp(-true_distance), self.identity[nearest] == group)

    @cached_property
    def embedding_identity(self) -> np.ndarray:
        """Identity group of each embedding (computed once; match() runs per detected cell)."""
        return np.array([self.identity[int(h)] for h in self.human_ids])

    def groups(self) -> list[list[int]]:
        members: dict[int, list[int]] = {}
        for human, group in sorted(self.identity.items()):
            members.setdefault(group, []).append(human)
        return list(members.values())


def view_directions(gallery: GallerySection) -> dict[str, np.ndarray]:
    """Unit vectors from the face to the camera for the 5 gallery views."""
    el, az = math.radians(gallery.elevation), math.radians(gallery.azimuth)
    return {
        "front": np.array([1.0, 0.0, 0.0]),
        "above": np.array([math.cos(el), 0.0, math.sin(el)]),
        "below": np.array([math.cos(el), 0.0, -math.sin(el)]),
        "left": np.array([math.cos(az), -math.sin(az), 0.0]),
        "right": np.array([math.cos(az), math.sin(az), 0.0]),
    }


def cache_key(pack: HumanPack, human_id: int, config: GallerySettings, backend_info: dict) -> str:
    human = pack.load(human_id)  # pose as placed by this code, so a change of facing invalidates the cache
    recipe = {
        "codebase": CODEBASE_VERSION,
        "human": pack.human_hash(human_id),
        "pose": [round(human.yaw_deg, 4)] + [round(float(v), 5) for v in human.face_center],
        "gallery": dataclasses.asdict(config.gallery),
        "camera": {k: v for k, v in dataclasses.asdict(config.camera).items() if k != "cull"},  # the gallery never culls
        "embedding_threads": GALLERY_THREADS,  # before it was fixed, a gallery's bits followed the core count
        "face": dataclasses.asdict(config.face),
        "backend": backend_info,
    }
    return hashlib.sha256(json.dumps(recipe, sort_keys=True).encode()).hexdigest()[:20]


def gallery_views(pack: HumanPack, human_id: int, observer: Observer, config: GallerySettings,
                  embed: bool = True) -> Iterator[tuple[str, View]]:
    """(name, View) of each of a human's unoccluded gallery views, each rendered when it is asked for."""
    human = pack.load(human_id)
    scene = build_scene(human, [], config.camera)
    observer.renderer.bind(scene)
    for name, direction in view_directions(config.gallery).items():
        scene.set_camera(human.face_center + config.gallery.distance * direction, forward=-direction)
        yield name, observer.look(scene, human, embed=embed, occlusion=False)


def render_views(pack: HumanPack, human_id: int, observer: Observer, config: GallerySettings) -> np.ndarray:
    vectors = []
    for name, view in gallery_views(pack, human_id, observer, config):  # stops at the first view without a face
        if view.embedding is None:
            raise GalleryError(f"gallery view {name!r} of human {human_id}: no face detected; check camera.fovy/gallery angles")
        vectors.append(view.embedding)
    return np.stack(vectors)


def build_gallery(pack: HumanPack, observer: Observer, config: GallerySettings, progress=None) -> Gallery:
    """Embeddings of every human's 5 views, from the cache where present, the rest rendered by `observer`."""
    def render(missing: list[int]) -> Iterator[tuple[int, np.ndarray]]:
        return ((human_id, _render_or_skip(pack, human_id, observer, config)) for human_id in missing)

    return _assemble(pack, config, _embeddings(pack, config, observer.backend.describe(), render, progress))


def render_gallery(pack: HumanPack, config: GallerySettings, progress=None, backend=None, workers: int = 1) -> Gallery:
    """build_gallery with a renderer of its own (freed after) and `backend`, by default the config's; with
    `workers` > 1 the humans missing from the cache render on that many local processes (the same bits:
    each human's views are rendered and embedded alone, on GALLERY_THREADS threads)."""
    backend = backend or backend_for(config.face)

    def render(missing: list[int]) -> Iterator[tuple[int, np.ndarray]]:
        if workers > 1 and len(missing) > 1:
            return process_map(_start_worker, (pack, config), _render_in_worker, missing, min(workers, len(missing)))
        return _render_here(pack, config, backend, missing)

    return _assemble(pack, config, _embeddings(pack, config, backend.describe(), render, progress))


def _render_here(pack: HumanPack, config: GallerySettings, backend, missing: list[int]) -> Iterator[tuple[int, np.ndarray]]:
    renderer = Renderer(config.camera.width, config.camera.height)
    try:
        observer = Observer(renderer, backend, config.camera, config.face)
        for human_id in missing:
            yield human_id, _render_or_skip(pack, human_id, observer, config)
    finally:
        renderer.close()


def _render_or_skip(pack: HumanPack, human_id: int, observer: Observer, config: GallerySettings) -> np.ndarray:
    """A human's (5, D) gallery embeddings; (0, 0) when a view has no face and the pack skips such humans."""
    try:
        with embedding_threads(GALLERY_THREADS):
            return render_views(pack, human_id, observer, config)
    except GalleryError:
        if not pack.skip_undetected:
            raise
        return np.zeros((0, 0), np.float32)  # remembered: this identity has a view no detector finds


_WORKER: dict = {}  # a gallery worker process's pack, settings and observer


def _start_worker(pack: HumanPack, config: GallerySettings) -> None:
    renderer = Renderer(config.camera.width, config.camera.height)  # freed when the worker exits
    _WORKER.update(pack=pack, config=config, observer=Observer(renderer, backend_for(config.face), config.camera, config.face))


def _render_in_worker(human_id: int) -> tuple[int, np.ndarray]:
    return human_id, _render_or_skip(_WORKER["pack"], human_id, _WORKER["observer"], _WORKER["config"])


def _embeddings(pack: HumanPack, config: GallerySettings, backend_info: dict, render, progress) -> dict[int, np.ndarray]:
    """{human id: embeddings} read from the cache, the missing ones from render(missing) and cached."""
    folder = config.cache_dir / "gallery"
    folder.mkdir(parents=True, exist_ok=True)
    paths = {h: folder / f"human_{h:02d}-{cache_key(pack, h, config, backend_info)}.npy" for h in pack.ids}
    found: dict[int, np.ndarray] = {}
    for human_id, path in paths.items():
        try:
            emb = np.load(path)
            if emb.shape[0] not in (len(VIEWS), 0):
                raise ValueError(f"{path}: {emb.shape[0]} views")
        except (OSError, ValueError, EOFError):  # missing or corrupt cache entry: render it again
            continue
        found[human_id] = emb
        if progress is not None:
            progress.update(1)
    for human_id, emb in render([h for h in pack.ids if h not in found]):
        with atomic_path(paths[human_id], suffix=".npy") as tmp:
            np.save(tmp, emb)
        found[human_id] = emb
        if progress is not None:
            progress.update(1)
    return found


def _assemble(pack: HumanPack, config: GallerySettings, found: dict[int, np.ndarray]) -> Gallery:
    ids, vectors = [], []
    skipped = [h for h in pack.ids if found[h].shape[0] == 0]
    for human_id in pack.ids:
        if found[human_id].shape[0]:
            ids.extend([human_id] * len(VIEWS))
            vectors.append(found[human_id])
    if len(vectors) < 2:
        raise GalleryError(f"only {len(vectors)} of {len(pack.ids)} humans have all {len(VIEWS)} gallery views detected; "
                           "check camera.fovy and the gallery angles")
    embeddings = np.concatenate(vectors).astype(np.float32)
    human_ids = np.array(ids, dtype=np.int16)
    groups = identity_groups(human_ids, embeddings, config.splits.duplicate_distance, config.splits.known_duplicates)
    return Gallery(human_ids, embeddings, groups, tuple(skipped))


def identity_groups(human_ids: np.ndarray, embeddings: np.ndarray, threshold: float, known: tuple[tuple[int, ...], ...] = ()) -> dict[int, int]:
    """Union humans whose mean same-view embedding distance is below `threshold`, and `known` groups."""
    unique = sorted(set(int(h) for h in human_ids))
    per_human = {h: embeddings[human_ids == h] for h in unique}
    parent = {h: h for h in unique}

    def root(h: int) -> int:
        while parent[h] != h:
            h = parent[h]
        return h

    def union(a: int, b: int) -> None:
        ra, rb = root(a), root(b)
        parent[max(ra, rb)] = min(ra, rb)

    for i, a in enumerate(unique):
        for b in unique[i + 1:]:
            if float(np.linalg.norm(per_human[a] - per_human[b], axis=1).mean()) < threshold:
                union(a, b)
    for group in known:
        members = [h for h in group if h in parent]
        for other in members[1:]:
            union(members[0], other)
    return {h: root(h) for h in unique}


def duplicate_check(gallery: Gallery, threshold: float) -> dict:
    """What the near-duplicate check found, for info.json: groups and the distances behind them."""
    unique = sorted(set(int(h) for h in gallery.human_ids))

    def distance(a: int, b: int) -> float:
        return float(np.linalg.norm(gallery.embeddings[gallery.human_ids == a] - gallery.embeddings[gallery.human_ids == b], axis=1).mean())

    between = [distance(a, b) for i, a in enumerate(unique) for b in unique[i + 1:] if gallery.identity[a] != gallery.identity[b]]
    groups = [g for g in gallery.groups() if len(g) > 1]
    return {
        "threshold": threshold,
        "groups": groups,
        "group_distances": {f"{g[0]}-{h}": round(distance(g[0], h), 4) for g in groups for h in g[1:]},
        "min_between_identities": round(min(between), 4) if between else None,
        "mean_between_identities": round(float(np.mean(between)), 4) if between else None,
    }
