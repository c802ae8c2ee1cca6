"""The occluder pool on disk: `catalog.json` plus one `<object_id>.npz` per object.

    from pipelines.assets.pool import load_pool, pool_hash
    objects = load_pool(Path(".cache/objects"))   # list[Occluder], sorted by object_id
    print(len(objects), objects[0].object_id, pool_hash(Path(".cache/objects")))

`make assets` builds the pool (pipelines/make_assets.py). Each `.npz` holds arrays
`vert_i`, `face_i`, `rgba_i` per part; the catalog records each file's sha256, and the
sha256 of the catalog's content (less the wheels' file hashes) is the pool hash that
dataset version ids include.
"""

from __future__ import annotations

import hashlib
import io
import json
import zipfile
from pathlib import Path

import numpy as np

from core.files import json_text, sha256_file, write_bytes_atomic
from pipelines.assets.occluder import Occluder, OccluderPart, OccluderPoolError

POOL_VERSION = 1
CATALOG = "catalog.json"


def npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    """An .npz archive with fixed timestamps, so equal arrays give equal bytes (np.savez stamps the time)."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
        for key, array in arrays.items():
            item = io.BytesIO()
            np.lib.format.write_array(item, np.ascontiguousarray(array), allow_pickle=False)
            info = zipfile.ZipInfo(f"{key}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            archive.writestr(info, item.getvalue())
    return buffer.getvalue()


def _npz_bytes(occluder: Occluder) -> bytes:
    """An occluder's parts as one .npz (vert_i, face_i, rgba_i)."""
    arrays = {}
    for i, part in enumerate(occluder.parts):
        arrays |= {f"vert_{i}": part.vert, f"face_{i}": part.face, f"rgba_{i}": np.array(part.rgba, dtype=np.float64)}
    return npz_bytes(arrays)


def write_pool(objects: list[Occluder], pool_dir: Path, sources: dict, *, seed: int = 0,
               skipped: list | None = None) -> Path:
    """Write one `<object_id>.npz` per object, then `catalog.json`; returns the catalog path."""
    pool_dir = Path(pool_dir)
    pool_dir.mkdir(parents=True, exist_ok=True)
    entries = []
    for occ in sorted(objects, key=lambda o: o.object_id):
        file = f"{occ.object_id}.npz"
        data = _npz_bytes(occ)
        write_bytes_atomic(pool_dir / file, data)
        entries.append({"object_id": occ.object_id, "kind": occ.kind, "source": occ.source, "license": occ.license,
                        "source_path": occ.source_path, "size_m": occ.size_m, "file": file,
                        "sha256": hashlib.sha256(data).hexdigest(), "n_parts": len(occ.parts), "n_tri": occ.n_tri})
    catalog = {"pool_version": POOL_VERSION, "seed": seed, "objects": entries, "sources": sources,
               "skipped": [{"object_id": i, "reason": r} for i, r in (skipped or [])]}
    path = pool_dir / CATALOG
    write_bytes_atomic(path, json_text(catalog, indent=1, sort_keys=True).encode())
    return path


def _read_catalog(pool_dir: Path) -> dict:
    path = Path(pool_dir) / CATALOG
    fix = "run `make assets` (activeface-assets --out DIR) to build it"
    if not path.is_file():
        raise OccluderPoolError(f"occluder pool catalog {path} is missing; {fix}")
    try:
        catalog = json.loads(path.read_text())
        if catalog["pool_version"] != POOL_VERSION or not isinstance(catalog["objects"], list):
            raise ValueError(f"pool_version {catalog['pool_version']} != {POOL_VERSION}")
    except (ValueError, KeyError, TypeError) as error:
        raise OccluderPoolError(f"occluder pool catalog {path} is corrupt ({error}); delete it and {fix}") from None
    return catalog


def pool_complete(pool_dir: Path, seed: int) -> bool:
    try:
        catalog = _read_catalog(pool_dir)
    except OccluderPoolError:
        return False
    if catalog.get("seed") != seed:
        return False
    try:
        return all((pool_dir / e["file"]).is_file() and sha256_file(pool_dir / e["file"]) == e["sha256"]
                   for e in catalog["objects"])
    except (KeyError, TypeError):
        return False


def load_pool(pool_dir: Path) -> list[Occluder]:
    """All occluders of a built pool, sorted by object_id; OccluderPoolError if missing or corrupt."""
    pool_dir = Path(pool_dir)
    catalog = _read_catalog(pool_dir)
    objects = []
    for entry in catalog["objects"]:
        try:
            path = pool_dir / entry["file"]
            if not path.is_file() or sha256_file(path) != entry["sha256"]:
                raise ValueError("file missing or sha256 differs from catalog.json")
            with np.load(path) as arrays:
                parts = tuple(OccluderPart(arrays[f"vert_{i}"], arrays[f"face_{i}"],
                                           tuple(float(x) for x in arrays[f"rgba_{i}"]))
                              for i in range(entry["n_parts"]))
            objects.append(Occluder(entry["object_id"], entry["kind"], entry["source"], entry["license"],
                                    entry["source_path"], float(entry["size_m"]), parts))
        except (KeyError, TypeError, ValueError, OSError, zipfile.BadZipFile) as error:
            raise OccluderPoolError(f"occluder pool {pool_dir}: bad entry {entry!r:.80} ({error}); "
                                    "run `make assets` to rebuild the pool") from None
    return sorted(objects, key=lambda o: o.object_id)


def pool_hash(pool_dir: Path) -> str:
    """sha256 (hex) of what the pool holds: catalog.json without the wheels' own file hashes.

    Each object entry carries its file's sha256, so equal meshes give an equal hash even where
    the index served another build of the same wheel (a wheel's bytes are provenance, not data).
    """
    catalog = _read_catalog(Path(pool_dir))
    content = dict(catalog, sources={name: {k: v for k, v in source.items() if k != "wheel_sha256"}
                                     for name, source in catalog.get("sources", {}).items()})
    return hashlib.sha256(json.dumps(content, sort_keys=True).encode()).hexdigest()
