"""Occluder placement that reliably hides part of the face (DESIGN.md "Occluder placement").

    drawn = draw_placements(occluders, human, pack, config.scene.scale_jitter, rng)   # random draws only
    placed = place_occluders(scene, renderer, drawn, human, camera_position, config.scene.placement_steps)

For each occluder: draw a target occlusion seen from the grid centre, a distance in
front of the face, a direction in the face plane and a random 3-axis rotation; then
slide the object along that direction (bisection on the rendered occlusion) until
the target is met. Naive box placement often misses the face.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from pipelines.assets.humans import Human
from pipelines.sim.grid import FORWARD, RIGHT, UP
from pipelines.sim.render import Renderer
from pipelines.sim.scene import Placement, Scene

PARKED = np.array([50.0, 50.0, -50.0])  # far out of view, used while another occluder is placed


@dataclass(frozen=True)
class DrawnPlacement:
    placement: Placement  # initial pose: on the line of sight (maximum occlusion)
    target: float
    direction: np.ndarray  # unit vector in the face plane
    reach: float  # slide distance at which the object surely clears the face


def random_quaternion(rng: np.random.Generator) -> np.ndarray:
    """Uniform random rotation (normalised 4-d Gaussian), w >= 0, wxyz."""
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def _yaw_quaternion(angle: float) -> np.ndarray:
    return np.array([np.cos(angle / 2), 0.0, 0.0, np.sin(angle / 2)])


def _extent(occluder) -> tuple[float, float]:
    """(lowest z, largest horizontal radius) of an occluder's vertices in its own frame."""
    verts = np.concatenate([part.vert for part in occluder.parts])
    return float(verts[:, 2].min()), float(np.linalg.norm(verts[:, :2], axis=1).max())


def draw_placements(occluders: list, human: Human, pack, scale_jitter: float, rng: np.random.Generator) -> list[DrawnPlacement]:
    """Random draws for each occluder, by the pack's style (tumble / upright / person)."""
    drawn = []
    for occluder in occluders:
        target = float(rng.uniform(*pack.occlusion_range))
        distance = float(rng.uniform(*pack.distance_range))
        if pack.style == "tumble":
            angle = float(rng.uniform(0.0, 2.0 * np.pi))
            quaternion = random_quaternion(rng)
            scale = float(rng.uniform(1.0 - scale_jitter, 1.0 + scale_jitter))
            direction = np.cos(angle) * RIGHT + np.sin(angle) * UP
            # large objects keep clear of the head: at least half their size (+10 cm) in front of the face
            distance = max(distance, min(0.55 * occluder.size_m * scale + 0.1, pack.distance_range[1]))
            position = human.face_center - distance * FORWARD
            reach = 0.9 * occluder.size_m * scale + human.face_height
        else:  # standing on the ground, slid sideways
            if pack.style == "person":  # faces the target (its back to the drone), slightly turned
                quaternion, scale = _yaw_quaternion(np.pi + float(rng.uniform(-0.25, 0.25))), 1.0
            else:
                quaternion = _yaw_quaternion(float(rng.uniform(0.0, 2.0 * np.pi)))
                scale = float(rng.uniform(1.0 - scale_jitter, 1.0 + scale_jitter))
            direction = RIGHT if rng.uniform() < 0.5 else -RIGHT
            lowest, radius = _extent(occluder)
            position = np.array([human.face_center[0] - distance * FORWARD[0], human.face_center[1], -lowest * scale])
            reach = radius * scale + human.face_height
        drawn.append(DrawnPlacement(Placement(occluder, position, quaternion, scale), target, direction, reach))
    return drawn


def place_occluders(scene: Scene, renderer: Renderer, drawn: list[DrawnPlacement], human: Human,
                    camera: np.ndarray, steps: int) -> list[Placement]:
    """Slide each occluder (the others parked) until its own occlusion meets its target."""
    scene.set_camera(camera)
    for k in range(len(drawn)):
        scene.move_occluder(k, PARKED, np.array([1.0, 0, 0, 0]))
    placed = []
    for k, item in enumerate(drawn):
        base, quat = item.placement.position, item.placement.quaternion

        def occlusion_at(shift: float) -> float:
            scene.move_occluder(k, base + shift * item.direction, quat)
            return renderer.face_occlusion()[0]

        lo, hi = 0.0, item.reach
        centred = occlusion_at(0.0)
        best = (abs(centred - item.target), 0.0)
        if centred > item.target:  # otherwise the object is too small: keep it centred
            for _ in range(steps):
                mid = 0.5 * (lo + hi)
                occ = occlusion_at(mid)
                best = min(best, (abs(occ - item.target), mid))
                lo, hi = (mid, hi) if occ > item.target else (lo, mid)
        shift = best[1]
        placed.append(replace(item.placement, position=base + shift * item.direction))
        scene.move_occluder(k, PARKED, quat)
    for k, placement in enumerate(placed):
        scene.move_occluder(k, placement.position, placement.quaternion)
    return placed
