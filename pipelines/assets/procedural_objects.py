"""Procedural occluder shapes built from trimesh primitives.

    from pipelines.assets.procedural_objects import RECIPES, build_procedural
    kind, count, size_range, make = RECIPES[0]
    pieces = make(np.random.default_rng(0))        # [(trimesh.Trimesh, (r, g, b, a)), ...]
    objects = build_procedural(np.random.default_rng(0))   # list[Occluder], the pool's procedural part

Each builder takes a `numpy.random.Generator` and returns a list of
`(mesh, rgba)` pieces in metres, z up, at roughly real size. `make_occluder`
merges pieces of the same colour into parts, centres the
object and rescales it to a size drawn from the recipe's `size_range`.
All randomness comes from the generator passed in; there is no global state.
"""

from __future__ import annotations

import numpy as np
import trimesh
from trimesh import creation, transformations

from pipelines.assets.occluder import PROCEDURAL_LICENSE, Occluder, make_occluder

Piece = tuple[trimesh.Trimesh, tuple[float, float, float, float]]

# Base colours (RGB); builders jitter them a little with the generator.
PALETTE = {
    "red": (0.78, 0.12, 0.12), "orange": (0.93, 0.47, 0.10), "yellow": (0.95, 0.80, 0.15),
    "green": (0.20, 0.55, 0.22), "teal": (0.10, 0.50, 0.50), "blue": (0.15, 0.30, 0.75),
    "purple": (0.45, 0.22, 0.60), "pink": (0.90, 0.50, 0.65), "brown": (0.45, 0.30, 0.18),
    "beige": (0.85, 0.76, 0.60), "white": (0.92, 0.92, 0.90), "grey": (0.50, 0.50, 0.52),
    "black": (0.10, 0.10, 0.11), "silver": (0.72, 0.73, 0.76),
}
LEAF_GREENS = ("green", "teal")


def colour(rng: np.random.Generator, name: str | None = None, jitter: float = 0.06):
    """An opaque rgba near palette colour `name` (a random one if None)."""
    if name is None:
        name = str(rng.choice(sorted(PALETTE)))
    rgb = np.clip(np.array(PALETTE[name]) + rng.uniform(-jitter, jitter, 3), 0.0, 1.0)
    return (float(rgb[0]), float(rgb[1]), float(rgb[2]), 1.0)


def _moved(mesh: trimesh.Trimesh, pos=(0.0, 0.0, 0.0), rot=None) -> trimesh.Trimesh:
    """Rotate (4x4 or None) then translate a mesh; returns the same mesh."""
    if rot is not None:
        mesh.apply_transform(rot)
    mesh.apply_translation(pos)
    return mesh


def box(ext, pos=(0, 0, 0), rot=None):
    return _moved(creation.box(extents=ext), pos, rot)


def cylinder(radius, height, pos=(0, 0, 0), rot=None, sections=24):
    return _moved(creation.cylinder(radius=radius, height=height, sections=sections), pos, rot)


def sphere(radius, pos=(0, 0, 0), scale=(1, 1, 1), subdivisions=2):
    mesh = creation.icosphere(subdivisions=subdivisions, radius=radius)
    mesh.apply_scale(scale)
    return _moved(mesh, pos)


def lathe(profile, pos=(0, 0, 0), sections=24):
    """Solid of revolution around z from (radius, z) points; start and end on the axis."""
    return _moved(creation.revolve(np.asarray(profile, dtype=float), sections=sections), pos)


def rot_x(angle):
    return transformations.rotation_matrix(angle, [1, 0, 0])


def rot_y(angle):
    return transformations.rotation_matrix(angle, [0, 1, 0])


def rot_z(angle):
    return transformations.rotation_matrix(angle, [0, 0, 1])


# --- simple primitives -------------------------------------------------------

def make_box(rng):
    return [(box(rng.uniform(0.3, 1.0, 3)), colour(rng))]


def make_cylinder(rng):
    return [(cylinder(rng.uniform(0.15, 0.5), rng.uniform(0.3, 1.0), sections=32), colour(rng))]


def make_sphere(rng):
    scale = (1.0, rng.uniform(0.6, 1.0), rng.uniform(0.6, 1.0))   # sphere or ellipsoid
    return [(sphere(0.5, scale=scale, subdivisions=3), colour(rng))]


def make_capsule(rng):
    mesh = creation.capsule(height=rng.uniform(0.3, 1.0), radius=rng.uniform(0.1, 0.3), count=[16, 16])
    return [(mesh, colour(rng))]


# --- composites --------------------------------------------------------------

def make_monitor(rng):
    w = rng.uniform(0.45, 0.65)
    h = w * rng.uniform(0.55, 0.65)
    lift = rng.uniform(0.10, 0.16)
    body = colour(rng, str(rng.choice(["black", "grey", "silver", "white"])))
    return [
        (box((w, 0.03, h), (0, 0, lift + h / 2)), body),
        (box((w * 0.94, 0.004, h * 0.9), (0, -0.016, lift + h / 2)), colour(rng, "black", 0.03)),
        (box((0.05, 0.03, lift + 0.02), (0, 0.03, lift / 2)), body),
        (box((w * 0.4, 0.2, 0.015), (0, 0.02, 0.0075)), body),
    ]


def make_plant(rng):
    r_pot = rng.uniform(0.09, 0.14)
    h_pot = r_pot * rng.uniform(1.2, 1.6)
    pot = lathe([(0, 0), (r_pot * 0.75, 0), (r_pot, h_pot), (0, h_pot)])
    pieces = [(pot, colour(rng, str(rng.choice(["brown", "orange", "white", "grey"]))))]
    pieces.append((cylinder(r_pot * 0.95, 0.01, (0, 0, h_pot)), colour(rng, "brown", 0.03)))
    leaf = colour(rng, str(rng.choice(LEAF_GREENS)))
    for _ in range(int(rng.integers(4, 9))):
        angle = rng.uniform(0, 2 * np.pi)
        reach = rng.uniform(0.02, 0.15)
        z = h_pot + rng.uniform(0.05, 0.35)
        centre = (reach * np.cos(angle), reach * np.sin(angle), z)
        size = rng.uniform(0.06, 0.12)
        pieces.append((sphere(size, centre, (1.0, rng.uniform(0.5, 1.0), rng.uniform(0.4, 0.8)), 1), leaf))
    pieces.append((cylinder(0.008, 0.3, (0, 0, h_pot + 0.15), sections=8), colour(rng, "green", 0.03)))
    return pieces


def make_sign(rng):
    height = rng.uniform(1.6, 2.4)
    pole = (cylinder(0.03, height, (0, 0, height / 2), sections=16), colour(rng, "silver", 0.03))
    plate_colour = colour(rng, str(rng.choice(["red", "blue", "yellow", "white", "green"])))
    shape = int(rng.integers(0, 3))
    top = height - 0.3
    if shape == 0:   # round sign
        plate = cylinder(0.3, 0.02, (0, -0.04, top), rot_x(np.pi / 2), sections=32)
    elif shape == 1:   # octagon (stop sign)
        plate = cylinder(0.3, 0.02, (0, -0.04, top), rot_x(np.pi / 2) @ rot_y(np.pi / 8), sections=8)
    else:   # rectangle
        plate = box((0.6, 0.02, 0.45), (0, -0.04, top))
    return [pole, (plate, plate_colour)]


def make_lamp(rng):
    floor_lamp = bool(rng.integers(0, 2))
    height = rng.uniform(1.3, 1.7) if floor_lamp else rng.uniform(0.35, 0.55)
    base_r = 0.14 if floor_lamp else 0.08
    metal = colour(rng, str(rng.choice(["black", "silver", "grey"])))
    shade_h = height * (0.18 if floor_lamp else 0.35)
    r_top, r_bot = shade_h * 0.5, shade_h * 0.9
    z0 = height - shade_h
    # open-looking shade: solid frustum, good enough for an occluder
    shade = lathe([(0, z0), (r_bot, z0), (r_top, height), (0, height)], sections=32)
    return [
        (cylinder(base_r, 0.03, (0, 0, 0.015), sections=32), metal),
        (cylinder(0.012, z0, (0, 0, z0 / 2), sections=12), metal),
        (shade, colour(rng, str(rng.choice(["white", "beige", "red", "teal"])))),
    ]


def make_book_stack(rng):
    pieces, z = [], 0.0
    for _ in range(int(rng.integers(2, 6))):
        ext = (rng.uniform(0.15, 0.25), rng.uniform(0.11, 0.17), rng.uniform(0.02, 0.05))
        pos = (rng.uniform(-0.015, 0.015), rng.uniform(-0.015, 0.015), z + ext[2] / 2)
        pieces.append((box(ext, pos, rot_z(rng.uniform(-0.3, 0.3))), colour(rng)))
        z += ext[2]
    return pieces


def make_bottle(rng):
    r = rng.uniform(0.03, 0.045)
    body_h = rng.uniform(0.15, 0.22)
    neck_r = r * rng.uniform(0.3, 0.45)
    shoulder = body_h + r * 1.2
    top = shoulder + rng.uniform(0.04, 0.08)
    glass = colour(rng, str(rng.choice(["green", "brown", "blue", "white", "teal"])))
    body = lathe([(0, 0), (r, 0), (r, body_h), (neck_r, shoulder), (neck_r, top), (0, top)])
    cap = cylinder(neck_r * 1.15, 0.02, (0, 0, top + 0.01), sections=16)
    return [(body, glass), (cap, colour(rng, str(rng.choice(["red", "white", "black", "yellow"]))))]


def make_spoon(rng):
    length = rng.uniform(0.15, 0.2)
    metal = colour(rng, "silver", 0.04)
    handle = creation.capsule(height=length * 0.65, radius=0.005, count=[8, 8])
    handle = _moved(handle, (length * 0.3, 0, 0), rot_y(np.pi / 2))
    bowl = sphere(0.025, (-length * 0.12, 0, 0), (1.4, 1.0, 0.35))
    return [(handle, metal), (bowl, metal)]


def make_umbrella(rng):
    radius = rng.uniform(0.45, 0.6)
    shaft_h = rng.uniform(0.75, 0.9)
    dome = radius * 0.45
    ring = np.linspace(0, np.pi / 2, 8)
    # canopy: thin shell of revolution (outer dome, then slightly lower inner dome)
    outer = [(radius * np.sin(a), shaft_h - dome + dome * np.cos(a) * 1.0) for a in ring[::-1]]
    inner = [(x * 0.98, z - 0.02) for x, z in outer[::-1]]
    profile = [(0, shaft_h + 0.005)] + outer[1:] + inner[:-1] + [(0, shaft_h - 0.02)]
    canopy = lathe(profile, sections=int(rng.integers(8, 13)))
    cloth = colour(rng, str(rng.choice(["black", "red", "blue", "yellow", "purple"])))
    handle = creation.torus(major_radius=0.04, minor_radius=0.01, major_sections=16, minor_sections=8)
    handle = _moved(handle, (0.04, 0, 0.0), rot_x(np.pi / 2))
    return [
        (canopy, cloth),
        (cylinder(0.008, shaft_h, (0, 0, shaft_h / 2), sections=10), colour(rng, "silver", 0.03)),
        (handle, colour(rng, str(rng.choice(["black", "brown"])))),
    ]


def make_tree(rng):
    height = rng.uniform(1.5, 2.5)
    trunk_h = height * rng.uniform(0.4, 0.55)
    pieces = [(cylinder(height * 0.03, trunk_h, (0, 0, trunk_h / 2), sections=12), colour(rng, "brown"))]
    leaf = colour(rng, str(rng.choice(LEAF_GREENS)))
    crown_r = (height - trunk_h) / 2
    for _ in range(int(rng.integers(3, 7))):
        offset = rng.uniform(-0.5, 0.5, 3) * crown_r
        centre = (offset[0], offset[1], trunk_h + crown_r + offset[2] * 0.6)
        pieces.append((sphere(crown_r * rng.uniform(0.5, 0.8), centre, rng.uniform(0.8, 1.2, 3), 1), leaf))
    return pieces


def make_phone(rng):
    w, h = rng.uniform(0.065, 0.08), rng.uniform(0.14, 0.165)
    case = colour(rng, str(rng.choice(["black", "silver", "blue", "pink", "red"])))
    return [
        (box((w, 0.008, h)), case),
        (box((w * 0.92, 0.001, h * 0.92), (0, -0.0045, 0)), colour(rng, "black", 0.02)),
    ]


def make_cup(rng):
    r = rng.uniform(0.035, 0.045)
    h = rng.uniform(0.08, 0.11)
    wall = 0.004
    # a cup with a real opening: outer wall, rim, inner wall down to a floor
    profile = [(0, 0), (r * 0.85, 0), (r, h), (r - wall, h), (r * 0.85 - wall, wall), (0, wall)]
    body_colour = colour(rng)
    pieces = [(lathe(profile, sections=32), body_colour)]
    if rng.uniform() < 0.7:
        handle = creation.torus(major_radius=h * 0.28, minor_radius=0.006, major_sections=16, minor_sections=8)
        pieces.append((_moved(handle, (r * 0.95, 0, h * 0.55), rot_x(np.pi / 2)), body_colour))
    return pieces


def make_microphone(rng):
    length = rng.uniform(0.18, 0.24)
    handle = lathe([(0, 0), (0.012, 0), (0.02, length), (0, length)], sections=20)
    return [
        (handle, colour(rng, str(rng.choice(["black", "grey"])))),
        (sphere(0.028, (0, 0, length + 0.02), subdivisions=2), colour(rng, "silver", 0.03)),
    ]


def make_traffic_light(rng):
    height = rng.uniform(2.0, 2.6)
    housing_h = 0.75
    z_house = height - housing_h / 2
    pieces = [
        (cylinder(0.05, height - housing_h, (0, 0, (height - housing_h) / 2), sections=16), colour(rng, "grey")),
        (box((0.28, 0.25, housing_h), (0, 0, z_house)), colour(rng, str(rng.choice(["black", "yellow"])))),
    ]
    for i, name in enumerate(["red", "yellow", "green"]):
        lamp = cylinder(0.08, 0.03, (0, -0.13, z_house + 0.23 - i * 0.23), rot_x(np.pi / 2), sections=20)
        pieces.append((lamp, colour(rng, name, 0.03)))
    return pieces


def make_chair(rng):
    seat_h = rng.uniform(0.42, 0.48)
    w = rng.uniform(0.4, 0.48)
    wood = colour(rng, str(rng.choice(["brown", "beige", "black", "white"])))
    seat = box((w, w, 0.04), (0, 0, seat_h))
    back = box((w, 0.03, 0.45), (0, w / 2 - 0.015, seat_h + 0.25))
    pieces = [(seat, wood), (back, wood)]
    for sx in (-1, 1):
        for sy in (-1, 1):
            leg = box((0.035, 0.035, seat_h), (sx * (w / 2 - 0.03), sy * (w / 2 - 0.03), seat_h / 2))
            pieces.append((leg, wood))
    return pieces


# (kind, how many, (min, max) largest extent in metres or None, builder)
RECIPES = [
    ("box", 4, (0.15, 0.5), make_box),
    ("cylinder", 3, (0.15, 0.5), make_cylinder),
    ("sphere", 3, (0.1, 0.4), make_sphere),
    ("capsule", 3, (0.15, 0.5), make_capsule),
    ("monitor", 3, (0.45, 0.7), make_monitor),
    ("plant", 3, (0.4, 0.8), make_plant),
    ("sign", 3, (1.2, 1.9), make_sign),
    ("lamp", 2, None, make_lamp),   # None: keep the builder's own size (desk or floor lamp)
    ("book_stack", 2, (0.2, 0.3), make_book_stack),
    ("bottle", 3, (0.2, 0.35), make_bottle),
    ("spoon", 2, (0.15, 0.2), make_spoon),
    ("umbrella", 2, (0.8, 1.1), make_umbrella),
    ("tree", 2, (1.3, 1.9), make_tree),
    ("phone", 2, (0.14, 0.17), make_phone),
    ("cup", 2, (0.09, 0.12), make_cup),
    ("microphone", 1, (0.18, 0.25), make_microphone),
    ("traffic_light", 1, (1.4, 1.9), make_traffic_light),
    ("chair", 1, (0.8, 1.0), make_chair),
]


# --- street furniture (the "urban" scenario) ------------------------------------

def make_pole(rng):
    height = rng.uniform(2.5, 4.0)
    radius = rng.uniform(0.05, 0.12)
    return [(cylinder(radius, height, (0, 0, height / 2), sections=16), colour(rng, str(rng.choice(["grey", "silver", "black", "green"]))))]


def make_post_bin(rng):
    """A litter bin clamped to a post, its body at head height."""
    post_h = rng.uniform(1.7, 2.0)
    z_bin = rng.uniform(1.3, 1.55)
    body = colour(rng, str(rng.choice(["green", "grey", "black", "orange"])))
    return [(cylinder(0.04, post_h, (0, 0, post_h / 2), sections=12), colour(rng, "grey")),
            (cylinder(rng.uniform(0.18, 0.26), rng.uniform(0.45, 0.6), (0, -0.25, z_bin), sections=20), body)]


# (kind, share of the props, (min, max) height in metres, builder): street furniture stands on the ground
URBAN_RECIPES = [
    ("pole", 0.2, (2.5, 4.0), make_pole),
    ("traffic_sign", 0.25, (2.0, 2.8), make_sign),
    ("traffic_light", 0.2, (2.4, 3.2), make_traffic_light),
    ("tree", 0.2, (3.0, 4.5), make_tree),
    ("bin", 0.15, (1.7, 2.0), make_post_bin),
]


def build_procedural(rng: np.random.Generator) -> list[Occluder]:
    """Procedural occluders (see `RECIPES`), deterministic for `rng`'s seed."""
    objects = []
    for kind, count, size_range, make in RECIPES:
        for index in range(count):
            pieces = [(mesh.vertices, mesh.faces, rgba) for mesh, rgba in make(rng)]
            if size_range is None:
                all_vert = np.concatenate([p[0] for p in pieces])
                size = float(np.ptp(all_vert, axis=0).max())
            else:
                size = float(rng.uniform(*size_range))
            object_id = f"proc-{kind.replace('_', '-')}-{index:02d}"
            objects.append(make_occluder(object_id, kind, "procedural", PROCEDURAL_LICENSE,
                                         f"procedural_objects.{make.__name__}", round(size, 3), pieces))
    return objects
