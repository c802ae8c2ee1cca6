"""A checkout laid out like the thesis repository, with generated humans written as Webots PROTO files.

Pack-format tests run on `activeface-humans`' output of it, so they need no ../shared folder.
"""

from pathlib import Path

import numpy as np
from PIL import Image

from pipelines.config import load_config
from pipelines.resolved import resolve_humans


def write_proto(path: Path, parts: list[tuple[str, np.ndarray, np.ndarray, np.ndarray, str | None]], scale=0.1) -> None:
    """A human PROTO as the thesis's exporter writes it: quads/triangles with separate UV indices."""
    shapes = []
    for name, vert, uv, face, texture in parts:
        url = f'baseColorMap ImageTexture {{ url [ "/home/x/{texture}" "{texture}" ] }}' if texture else ""
        index = " ".join(f"{a} {b} {c} -1" for a, b, c in face)
        shapes.append(f"""    Shape {{
      appearance DEF _{name} PBRAppearance {{
        baseColor 0.8 0.7 0.6
        {url}
        roughness 0.5
      }}
      geometry IndexedFaceSet {{
        coord Coordinate {{
          point [ {" ".join(f"{v:.6f}" for v in (vert / scale).ravel())} ]
        }}
        texCoord TextureCoordinate {{
          point [ {" ".join(f"{v:.6f}" for v in uv.ravel())} ]
        }}
        coordIndex [ {index} ]
        texCoordIndex [ {index} ]
        creaseAngle 1
      }}
    }}""")
    path.write_text(f"""#VRML_SIM R2022b utf8
PROTO {path.stem} [
  field SFVec3f scale {scale} {scale} {scale}
]
{{
Transform {{
  scale IS scale
  children [
{chr(10).join(shapes)}
  ]
}}
}}
""")


def make_thesis_checkout(root: Path) -> tuple[Path, dict]:
    """A thesis-like checkout under `root` holding generated humans 1-4 as PROTO files; (root, vertices)."""
    protos = root / "Webots_Files" / "protos"
    (protos / "textures").mkdir(parents=True)
    pack = resolve_humans(load_config("configs/smoke.toml"))
    Image.new("RGB", (64, 64), (200, 150, 120)).save(protos / "textures" / "skin_diffuse.png")
    Image.new("RGBA", (32, 32), (20, 20, 20, 0)).save(protos / "textures" / "brow.png")
    originals = {}
    for number, human_id in ((1, 1), (2, 2), (3, 3), (4, 4)):
        meta = pack.meta(human_id)
        vert, _, uv, face = pack._part_arrays(pack.root / f"human_{human_id:02d}", meta["shapes"][0])
        eye = np.asarray(meta["eye_center"])
        near_eye = (np.linalg.norm(vert[face].mean(axis=1) - eye, axis=1) < 0.03)
        parts = [("BODY_SKIN", vert, uv, face, "skin_diffuse.png"),
                 ("HIGH_POLY_EYE_BROWN", vert, uv, face[near_eye], None),
                 ("EYEBROW_EYEBROW", vert, uv, face[near_eye][:10], "brow.png")]
        if number == 2:
            parts[0] = ("BODY_SKIN", vert, uv, face, "missing_skin_diffuse.png")  # as 9 thesis humans lack their skin
        write_proto(protos / f"human_{number:02d}_standing.proto", parts)
        originals[number] = vert
    (protos / "Mavic2Pro.proto").write_text("#VRML_SIM R2022b utf8\nPROTO Mavic2Pro [ ] { }\n")
    return root, originals
