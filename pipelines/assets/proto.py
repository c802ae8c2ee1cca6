"""The thesis's Webots PROTO humans, converted into the human pack format that `HumanPack` reads.

    from pipelines.assets.proto import convert_protos
    convert_protos(Path("active-perception-face-recognition/Webots_Files/protos"), Path("/data/humans"))

Each `human_XX_standing.proto` is one Transform (scale 0.1, Z up) holding one Shape per
part: a PBRAppearance (baseColor, baseColorMap url, transparency) and an IndexedFaceSet
of polygons with separate coordinate and texture-coordinate indices. A part becomes one
`<k>_<name>.npz` (vertices split at UV seams, polygons fanned into triangles, smooth
normals); its texture is copied into the shared `textures/` folder, as PNG where its alpha
matters and JPEG otherwise (convert_texture). The layout is the one of the pack's README (docs/humans.md).
"""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from core.errors import ArgumentError, UserError
from core.files import read_text
from pipelines.assets.humans import smooth_normals

THESIS_MANIFEST = Path(__file__).with_name("thesis_pack.json")
PROTO_NAME = re.compile(r"human_(\d+)_standing\.proto")
# Longest side of a converted texture: the skin is read most closely, the rest at half that.
TEXTURE_SIDE = {"body": 2048}
TEXTURE_SIDE_DEFAULT = 1024
JPEG_QUALITY = 92
ALPHA_MIN_FRACTION = 0.001  # a texture keeps its alpha when this share of its texels is not opaque
FILE_STEM_MAX = 40  # characters of the part name in its .npz file name
AGES = ("young", "middleage", "old")  # MakeHuman skin names: <age>_<tone>_<gender>_diffuse<n>
SKIN_NAME = re.compile(rf"({'|'.join(AGES)})_[a-z]+_(male|female)_diffuse\d*\.png")
# Part kinds from the material name, first match wins (EYELASHES before EYE, hair styles by name).
KINDS = (
    ("eyelashes", ("EYELASH",)),
    ("eyebrows", ("EYEBROW",)),
    ("eye", ("EYE",)),
    ("body", ("BODY",)),
    ("shoe", ("SHOE",)),
    ("glasses", ("GLASSES",)),
    ("moustache", ("MOUSTACHE", "BEARD")),
    ("hair", ("HAIR", "AFRO", "BRAID", "PONYTAIL", "UNKEMPT", "LONG_LONG", "SHORT_SHORT", "BOB")),
)
NUMBER = r"[-+0-9.eE]+"


class ProtoError(UserError):
    """A PROTO file or folder cannot be converted (the message names it and the fix)."""


@dataclass(frozen=True)
class ProtoShape:
    name: str
    base_color: tuple[float, float, float]
    transparency: float
    texture: str | None  # file name of the baseColorMap, None without one
    points: np.ndarray  # (P, 3) float64, PROTO units
    uv_points: np.ndarray  # (T, 2) float64
    polygons: list[tuple[list[int], list[int]]]  # (coord indices, texcoord indices) per polygon


def part_kind(name: str) -> str:
    upper = name.upper()
    return next((kind for kind, words in KINDS if any(w in upper for w in words)), "clothes")


def _numbers(block: str, width: int, what: str, path: Path) -> np.ndarray:
    values = np.array(block.split(), dtype=np.float64) if block.strip() else np.zeros(0)
    if len(values) % width:
        raise ProtoError(f"{path}: {what} holds {len(values)} numbers, not a multiple of {width}; is the file complete?")
    return values.reshape(-1, width)


def _block(text: str, pattern: str, path: Path, what: str) -> str:
    found = re.search(pattern + r"\s*\[([^\]]*)\]", text, re.S)
    if found is None:
        raise ProtoError(f"{path}: a Shape has no {what}; is it a Webots human PROTO?")
    return found.group(1)


def parse_proto(path: Path) -> tuple[tuple[float, float, float], list[ProtoShape]]:
    """(scale, shapes) of one human PROTO file."""
    text = read_text(path, ProtoError, "PROTO file")
    scale = re.search(rf"field\s+SFVec3f\s+scale\s+({NUMBER})\s+({NUMBER})\s+({NUMBER})", text)
    scale_xyz = tuple(float(v) for v in scale.groups()) if scale else (1.0, 1.0, 1.0)
    starts = [m.start() for m in re.finditer(r"\bShape\s*\{", text)]
    if not starts:
        raise ProtoError(f"{path}: no Shape nodes; is it a Webots human PROTO?")
    shapes = []
    for start, end in zip(starts, [*starts[1:], len(text)]):
        body = text[start:end]
        name = re.search(r"appearance\s+(?:DEF\s+(\S+)\s+)?\w+\s*\{", body)
        color = re.search(rf"baseColor\s+({NUMBER})\s+({NUMBER})\s+({NUMBER})", body)
        transparency = re.search(rf"transparency\s+({NUMBER})", body)
        url = re.search(r"url\s*\[([^\]]*)\]", body)
        names = re.findall(r'"([^"]*)"', url.group(1)) if url else []
        coord_index = _numbers(_block(body, r"coordIndex", path, "coordIndex"), 1, "coordIndex", path).ravel().astype(np.int64)
        tex_index = _numbers(_block(body, r"texCoordIndex", path, "texCoordIndex"), 1, "texCoordIndex", path).ravel().astype(np.int64)
        if len(coord_index) != len(tex_index):
            raise ProtoError(f"{path}: coordIndex ({len(coord_index)}) and texCoordIndex ({len(tex_index)}) differ in length")
        polygons, cut = [], np.flatnonzero(coord_index < 0)
        for a, b in zip(np.r_[0, cut[:-1] + 1], cut):
            if b - a >= 3:
                polygons.append((coord_index[a:b].tolist(), tex_index[a:b].tolist()))
        shapes.append(ProtoShape(
            name=(name.group(1) or f"PART_{len(shapes)}").lstrip("_") if name else f"PART_{len(shapes)}",
            base_color=tuple(float(v) for v in color.groups()) if color else (1, 1, 1),  # the pack writes the default as integers
            transparency=float(transparency.group(1)) if transparency else 0.0,
            texture=Path(names[-1].replace("\\", "/")).name if names else None,
            points=_numbers(_block(body, r"Coordinate\s*\{\s*point", path, "Coordinate points"), 3, "Coordinate points", path),
            uv_points=_numbers(_block(body, r"TextureCoordinate\s*\{\s*point", path, "TextureCoordinate points"), 2,
                               "TextureCoordinate points", path),
            polygons=polygons,
        ))
    return scale_xyz, shapes


def shape_mesh(shape: ProtoShape, scale: tuple[float, float, float], path: Path) -> dict[str, np.ndarray]:
    """vert/normal/uv/face arrays: one vertex per (coordinate, UV value) pair, triangles fanned."""
    corners = np.array([(c, t) for coords, texs in shape.polygons for c, t in zip(coords, texs)], dtype=np.int64).reshape(-1, 2)
    if len(corners) == 0:
        raise ProtoError(f"{path}: part {shape.name} has no polygons")
    if corners[:, 0].max() >= len(shape.points) or corners[:, 1].max() >= len(shape.uv_points) or corners.min() < 0:
        raise ProtoError(f"{path}: part {shape.name} indexes past its coordinates; is the file complete?")
    # the exporter writes one texture coordinate per corner: merge equal UV values before pairing
    uv_values, uv_id = np.unique(shape.uv_points, axis=0, return_inverse=True)
    corners[:, 1] = uv_id.ravel()[corners[:, 1]]
    pairs, corner_vertex = np.unique(corners, axis=0, return_inverse=True)
    corner_vertex = corner_vertex.ravel()
    triangles, offset = [], 0
    for coords, _ in shape.polygons:
        ids = corner_vertex[offset:offset + len(coords)]
        triangles.extend((ids[0], ids[k], ids[k + 1]) for k in range(1, len(coords) - 1))
        offset += len(coords)
    face = np.asarray(triangles, dtype=np.int32)
    points = shape.points * np.asarray(scale)
    vert = points[pairs[:, 0]]
    normals = smooth_normals(points, pairs[face, 0])  # per coordinate, so that UV seams do not show
    return {"vert": vert.astype(np.float32), "normal": normals[pairs[:, 0]].astype(np.float32),
            "uv": uv_values[pairs[:, 1]].astype(np.float32), "face": face}


def convert_texture(source: Path, out_dir: Path, kind: str) -> tuple[str, bool, list[int]]:
    """Copy a texture into out_dir at most TEXTURE_SIDE px: PNG where its alpha matters, JPEG otherwise.

    Returns (file name, has alpha, source size). Alpha matters where at least ALPHA_MIN_FRACTION of the
    texels are not opaque: the braid hair and M_Suit_01 textures carry a few stray ones (0.002 % and
    0.005 %), and drawing those parts alpha-blended would change their draw order for nothing."""
    from PIL import Image

    try:
        with Image.open(source) as image:
            image.load()
            has_alpha = image.mode in ("RGBA", "LA") or (image.mode == "P" and "transparency" in image.info)
            image = image.convert("RGBA" if has_alpha else "RGB")
    except (OSError, ValueError) as exc:
        raise ProtoError(f"{source}: unreadable texture ({exc}); restore it from the thesis repository") from exc
    size = [image.width, image.height]
    if has_alpha:
        alpha = np.asarray(image.getchannel("A"))
        has_alpha = bool((alpha < 255).mean() >= ALPHA_MIN_FRACTION)
    side = min(max(image.size), TEXTURE_SIDE.get(kind, TEXTURE_SIDE_DEFAULT))
    if max(image.size) > side:  # resized with its alpha, then flattened: the pack's bytes
        image = image.resize((side * image.width // max(image.size), side * image.height // max(image.size)), Image.LANCZOS)
    if not has_alpha:
        image = image.convert("RGB")
    name = f"{source.stem}_{side}.{'png' if has_alpha else 'jpg'}"
    if not (out_dir / name).is_file():
        image.save(out_dir / name, **({} if has_alpha else {"quality": JPEG_QUALITY}))
    return name, has_alpha, size


def _skin_words(name: str) -> tuple[set[str], int | None, str]:
    """(words other than the age, age rank or None, variant digits) of a MakeHuman skin file name."""
    stem = Path(name).stem.lower()
    words = set(re.split(r"[_\W\d]+", stem)) - {"", "png", "jpg", "diffuse"}
    ages = [AGES.index(w) for w in words if w in AGES]
    variant = re.search(r"(\d*)$", stem).group(1)
    return words - set(AGES), (ages[0] if ages else None), variant


def skin_substitute(missing: str, available: list[str]) -> str | None:
    """The available skin nearest the missing one: most words shared (tone, gender), then the nearest
    age (young, middleage, old), then the same variant number, then the first name."""
    words, age, variant = _skin_words(missing)

    def rank(name: str) -> tuple:
        other_words, other_age, other_variant = _skin_words(name)
        distance = abs(age - other_age) if age is not None and other_age is not None else len(AGES)
        return (-len(words & other_words), distance, other_variant != variant, name)

    return min(available, key=rank) if available else None


def _round4(values: np.ndarray) -> list[float]:
    """Metres to 0.1 mm, as float32: the precision meta.json records."""
    return np.asarray(values, dtype=np.float32).round(4).tolist()


def shape_entry(k: int, shape: ProtoShape, arrays: dict[str, np.ndarray]) -> dict:
    """The part's meta.json entry before its texture: names, material and counts, in the pack's key order."""
    sizes: dict[str, int] = {}
    for coords, _ in shape.polygons:
        sizes[str(len(coords))] = sizes.get(str(len(coords)), 0) + 1
    return {"file": f"{k}_{shape.name.lower()[:FILE_STEM_MAX]}.npz", "name": shape.name, "kind": part_kind(shape.name),
            "src_tex": shape.texture, "baseColor": list(shape.base_color), "transparency": shape.transparency,
            "n_coord": len(shape.points), "n_texcoord": len(shape.uv_points), "n_uv_unique": len(np.unique(shape.uv_points, axis=0)),
            "n_poly": len(shape.polygons), "poly_sizes": sizes, "n_vert": len(arrays["vert"]), "n_tri": len(arrays["face"]),
            "bbox": [_round4(arrays["vert"].min(axis=0)), _round4(arrays["vert"].max(axis=0))]}


def git_blob_sha1(path: Path) -> str:
    """The id git gives the file's bytes (`git hash-object`): what a checkout of any commit can be checked against."""
    data = path.read_bytes()
    return hashlib.sha1(b"blob %d\0" % len(data) + data).hexdigest()


@dataclass(frozen=True)
class ThesisSource:
    """The thesis repository's files the thesis pack is made from (pipelines/assets/thesis_pack.json)."""
    repository: str
    commit: str
    folder: str
    pack_hash: str  # HumanPack.pack_hash of the result
    files: dict[str, str]  # path under the protos folder -> git blob sha1
    absent: dict[int, str]  # humans of the repository the pack lacks, and why (listed in summary.json)

    @classmethod
    def load(cls) -> "ThesisSource":
        data = json.loads(THESIS_MANIFEST.read_text())
        return cls(data["repository"], data["commit"], data["folder"], data["pack_hash"], data["files"],
                   {int(k): v for k, v in data["absent"].items()})

    def recognises(self, protos: Path) -> bool:
        """Whether `protos` holds the thesis's first human, as this manifest knows it."""
        first = protos / "human_01_standing.proto"
        return first.is_file() and git_blob_sha1(first) == self.files["human_01_standing.proto"]

    def check(self, protos: Path) -> None:
        """ProtoError naming the first listed file that is missing or has other bytes."""
        for name, blob in self.files.items():
            path = protos / name
            if not path.is_file():
                raise ProtoError(f"{path}: missing, but the thesis pack is made from it; use a full checkout of {self.repository} "
                                 f"(commit {self.commit[:12]})")
            if git_blob_sha1(path) != blob:
                raise ProtoError(f"{path}: other bytes than the thesis pack was made from (git blob {blob[:12]}); "
                                 f"check out commit {self.commit[:12]} of {self.repository}")


def convert_protos(protos: Path, out: Path, log=print, source: ThesisSource | None = None) -> list[dict]:
    """Convert every human_XX_standing.proto under `protos` into the pack at `out`; returns the metas.

    With `source`, only the files it lists are read (others count as absent): the result is then the
    thesis pack byte for byte (meta.json, meshes, textures, summary.json), whether `protos` is a full
    clone or the partial snapshot the pack was first made from, so its pack hash and the thesis-pack
    version ids are the same for everyone (tests/pipelines/assets/test_thesis_pack.py)."""
    def readable(name: str) -> bool:
        return (protos / name).is_file() and (source is None or name in source.files)

    files = sorted((p for p in protos.glob("*.proto") if PROTO_NAME.fullmatch(p.name) and readable(p.name)),
                   key=lambda p: int(PROTO_NAME.fullmatch(p.name)[1]))
    if not files:
        raise ProtoError(f"{protos}: no human_XX_standing.proto files; pass the thesis checkout or its Webots_Files/protos folder")
    textures_in = protos / "textures"
    (out / "textures").mkdir(parents=True, exist_ok=True)
    parsed = {int(PROTO_NAME.fullmatch(p.name)[1]): (p, *parse_proto(p)) for p in files}
    skins = sorted({s.texture for _, _, shapes in parsed.values() for s in shapes
                    if part_kind(s.name) == "body" and s.texture and readable(f"textures/{s.texture}")}
                   | {p.name for p in textures_in.glob("*.png") if SKIN_NAME.fullmatch(p.name) and readable(f"textures/{p.name}")})
    metas = []
    for human, (path, scale, shapes) in parsed.items():
        folder = out / f"human_{human:02d}"
        folder.mkdir(exist_ok=True)
        meta: dict = {"human": human, "proto": path.name, "scale": list(scale), "shapes": []}
        eye_verts = []
        for k, shape in enumerate(shapes):
            arrays = shape_mesh(shape, scale, path)
            entry = shape_entry(k, shape, arrays)
            np.savez_compressed(folder / entry["file"], **arrays)
            texture = shape.texture
            if texture and not readable(f"textures/{texture}"):
                entry["tex_missing"] = True  # flat baseColor, as the pack README describes, unless a skin stands in
                texture = skin_substitute(texture, skins) if entry["kind"] == "body" else None
                if texture:
                    entry["tex_substitute"] = texture
            if texture:
                name, alpha, size = convert_texture(textures_in / texture, out / "textures", entry["kind"])
                entry.update(texture=f"../textures/{name}", tex_alpha=alpha, tex_orig_size=size)
            meta["shapes"].append(entry)
            if entry["kind"] == "eye":
                eye_verts.append(arrays["vert"])
        if not eye_verts or not any(e["kind"] == "body" for e in meta["shapes"]):
            raise ProtoError(f"{path}: no body or no eye part (kinds {[e['kind'] for e in meta['shapes']]}); is it a human PROTO?")
        eyes = np.concatenate(eye_verts)
        corners = np.array([corner for e in meta["shapes"] for corner in e["bbox"]])
        meta.update(bbox=[_round4(corners.min(axis=0)), _round4(corners.max(axis=0))],
                    eye_center=_round4(eyes.mean(axis=0)), eye_span=_round4(eyes.max(axis=0) - eyes.min(axis=0)))
        (folder / "meta.json").write_text(json.dumps(meta, indent=1, allow_nan=False))  # the pack's bytes: no final newline
        metas.append(meta)
        missing = sum(bool(e.get("tex_missing")) and "texture" not in e for e in meta["shapes"])
        log(f"human_{human:02d}: {len(shapes)} parts" + (f", {missing} texture(s) missing (flat colour)" if missing else ""))
    absent = [{"human": human, "error": why} for human, why in (source.absent.items() if source else ())]
    (out / "summary.json").write_text(json.dumps(sorted(metas + absent, key=lambda m: m["human"]), indent=1, allow_nan=False))
    return metas


def protos_folder(source: Path) -> Path:
    """The folder holding human_XX_standing.proto: the checkout, its Webots_Files or the protos folder itself."""
    for folder in (source / "Webots_Files" / "protos", source / "protos", source):
        if any(folder.glob("human_*_standing.proto")):
            return folder
    raise ArgumentError(f"--from {str(source)!r} holds no human_XX_standing.proto (looked in Webots_Files/protos, protos and "
                        "the folder itself); pass a checkout of github.com/Loufakis/active-perception-face-recognition")
