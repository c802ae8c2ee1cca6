"""The thesis's Webots PROTO humans, converted into the human pack format that `HumanPack` reads.

    from pipelines.assets.proto import convert_protos
    convert_protos(Path("active-perception-face-recognition/Webots_Files/protos"), Path("/data/humans"))

Each `human_XX_standing.proto` is one Transform (scale 0.1, Z up) holding one Shape per
part: a PBRAppearance (baseColor, baseColorMap url, transparency) and an IndexedFaceSet
of polygons with separate coordinate and texture-coordinate indices. A part becomes one
`<k>_<name>.npz` (vertices split at UV seams, polygons fanned into triangles, smooth
normals); its texture is copied into the shared `textures/` folder, as JPEG when opaque
and PNG when it has alpha. The layout is the one of the pack's README (docs/humans.md).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from core.errors import UserError
from core.files import json_text, read_text
from pipelines.assets.humans import smooth_normals

PROTO_NAME = re.compile(r"human_(\d+)_standing\.proto")
# Longest side of a converted texture: the skin is read most closely, the rest at half that.
TEXTURE_SIDE = {"body": 2048}
TEXTURE_SIDE_DEFAULT = 1024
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
            base_color=tuple(float(v) for v in color.groups()) if color else (1.0, 1.0, 1.0),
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


def convert_texture(source: Path, out_dir: Path, kind: str) -> tuple[str, bool]:
    """Copy a texture into out_dir (JPEG when opaque, PNG with alpha), at most TEXTURE_SIDE px; (file name, has alpha)."""
    from PIL import Image

    try:
        with Image.open(source) as image:
            image.load()
            has_alpha = image.mode in ("RGBA", "LA") or (image.mode == "P" and "transparency" in image.info)
            image = image.convert("RGBA" if has_alpha else "RGB")
    except (OSError, ValueError) as exc:
        raise ProtoError(f"{source}: unreadable texture ({exc}); restore it from the thesis repository") from exc
    if has_alpha and image.getchannel("A").getextrema()[0] == 255:
        image, has_alpha = image.convert("RGB"), False
    side = min(max(image.size), TEXTURE_SIDE.get(kind, TEXTURE_SIDE_DEFAULT))
    if max(image.size) > side:
        image = image.resize((side * image.width // max(image.size), side * image.height // max(image.size)), Image.LANCZOS)
    name = f"{source.stem}_{side}.{'png' if has_alpha else 'jpg'}"
    if not (out_dir / name).is_file():
        image.save(out_dir / name, **({} if has_alpha else {"quality": 92}))
    return name, has_alpha


def _skin_substitute(missing: str, available: list[str]) -> str | None:
    """The available skin texture sharing most words with the missing one's name."""
    words = set(re.split(r"[_\W\d]+", missing.lower())) - {"", "png", "jpg", "diffuse"}
    scored = [(len(words & set(re.split(r"[_\W\d]+", name.lower()))), name) for name in available]
    return max(scored)[1] if scored else None


def convert_protos(protos: Path, out: Path, log=print) -> list[dict]:
    """Convert every human_XX_standing.proto under `protos` into the pack at `out`; returns the metas."""
    files = sorted((p for p in protos.glob("*.proto") if PROTO_NAME.fullmatch(p.name)), key=lambda p: int(PROTO_NAME.fullmatch(p.name)[1]))
    if not files:
        raise ProtoError(f"{protos}: no human_XX_standing.proto files; pass the thesis checkout or its Webots_Files/protos folder")
    textures_in = protos / "textures"
    (out / "textures").mkdir(parents=True, exist_ok=True)
    parsed = {int(PROTO_NAME.fullmatch(p.name)[1]): (p, *parse_proto(p)) for p in files}
    skins = sorted({s.texture for _, _, shapes in parsed.values() for s in shapes
                    if part_kind(s.name) == "body" and s.texture and (textures_in / s.texture).is_file()})
    metas = []
    for human, (path, scale, shapes) in parsed.items():
        folder = out / f"human_{human:02d}"
        folder.mkdir(exist_ok=True)
        meta: dict = {"human": human, "proto": path.name, "scale": list(scale), "shapes": []}
        eye_verts = []
        for k, shape in enumerate(shapes):
            kind = part_kind(shape.name)
            arrays = shape_mesh(shape, scale, path)
            file = f"{k}_{shape.name.lower()}.npz"
            np.savez_compressed(folder / file, **arrays)
            entry = {"file": file, "name": shape.name, "kind": kind, "src_tex": shape.texture,
                     "baseColor": list(shape.base_color), "transparency": shape.transparency,
                     "n_vert": len(arrays["vert"]), "n_tri": len(arrays["face"]),
                     "bbox": [arrays["vert"].min(axis=0).tolist(), arrays["vert"].max(axis=0).tolist()], "tex_alpha": False}
            source = textures_in / shape.texture if shape.texture else None
            if source is not None and not source.is_file() and kind == "body" and (substitute := _skin_substitute(shape.texture, skins)):
                source, entry["tex_substitute"] = textures_in / substitute, True
            if source is not None and source.is_file():
                name, entry["tex_alpha"] = convert_texture(source, out / "textures", kind)
                entry["texture"] = f"../textures/{name}"
            elif shape.texture:
                entry["tex_missing"] = True  # flat baseColor, as the pack README describes
            meta["shapes"].append(entry)
            if kind == "eye":
                eye_verts.append(arrays["vert"])
        if not eye_verts or not any(e["kind"] == "body" for e in meta["shapes"]):
            raise ProtoError(f"{path}: no body or no eye part (kinds {[e['kind'] for e in meta['shapes']]}); is it a human PROTO?")
        eyes = np.concatenate(eye_verts).astype(np.float64)
        everything = np.array([b for e in meta["shapes"] for b in e["bbox"]])
        meta.update(bbox=[everything.min(axis=0).tolist(), everything.max(axis=0).tolist()],
                    eye_center=eyes.mean(axis=0).round(4).tolist(), eye_span=(eyes.max(axis=0) - eyes.min(axis=0)).round(4).tolist())
        (folder / "meta.json").write_text(json_text(meta, indent=1))
        metas.append(meta)
        missing = sum(bool(e.get("tex_missing")) for e in meta["shapes"])
        log(f"human_{human:02d}: {len(shapes)} parts" + (f", {missing} texture(s) missing (flat colour)" if missing else ""))
    (out / "summary.json").write_text(json_text(metas, indent=1))
    return metas
