"""The texture of a generated identity, painted in anny's UV layout (pipelines/assets/generated.py).

    regions, position, shade = paint_regions(template, uv, face, position_index, segments, eyes, 512)
    texture = paint_texture(generator, identity)   # (size, size, 3) uint8

Once per texture size, the mean body is rasterised into UV space: which texel lies where in
3-D, and which region (skin, lips, sclera, iris, pupil, lash, lid, cavity, shirt, trousers)
it belongs to; the skin is shaded by the hollows of the face and a key light, because MuJoCo
draws neither. Each identity then paints its own tone, lips, brows, hair, iris and clothes
on that map.
"""

from __future__ import annotations

import numpy as np

from pipelines.assets.humans import smooth_normals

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


def vertex_shade(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Per vertex: the baked shade of the skin (1 = as painted), from its hollows and the key light;
    vertices off the skin (eyeballs, mouth) get the light's ambient part only."""
    points = points.astype(np.float64)
    normals = smooth_normals(points, triangles)
    skin = np.unique(triangles)
    facing = np.zeros(len(points))
    facing[skin] = normals[skin] @ (np.array(KEY_LIGHT) / np.linalg.norm(KEY_LIGHT))
    lit = KEY_AMBIENT + (1 - KEY_AMBIENT) * np.clip(facing, 0, 1)
    return np.clip(1 - SHADE_STRENGTH * vertex_cavity(points, normals, skin), SHADE_FLOOR, 1) * lit


def vertex_cavity(points: np.ndarray, normals: np.ndarray, skin: np.ndarray, radii: tuple[float, ...] = SHADE_RADII) -> np.ndarray:
    """Per vertex of the head's `skin`: how far it lies below the mean of the skin within each radius, along
    its outward normal, over the radius, clipped at 0 and averaged over the radii (0 elsewhere)."""
    from scipy.spatial import cKDTree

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
    (size, size) float32: vertex_shade's hollows and key light, 1 = as painted).

    The regions that do not vary between identities are painted here: skin, clothes, cavities, lips,
    sclera, iris and pupil (by the angle from each eyeball's forward axis), lashes and lower lids."""
    from scipy.spatial import cKDTree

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
    skin = np.flatnonzero(regions.ravel() == REGIONS.index("skin"))
    for rim, band, name in zip(eye_rims(template, skin_triangles, eyes), (LASH_MM, LID_MM), ("lash", "lid")):
        if len(rim):
            gap, _ = cKDTree(rim).query(position.reshape(-1, 3)[skin])
            regions.ravel()[skin[gap < band / 1000]] = REGIONS.index(name)
    return regions, position, shade


def paint_texture(generator, identity: dict) -> np.ndarray:
    """The identity's texture (size, size, 3) uint8 in anny's UV layout, on an AnnyGenerator's regions,
    region_texels, head_texels and shade."""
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
