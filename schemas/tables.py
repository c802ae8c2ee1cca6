"""Arrow schemas of every table of a dataset version, and their validation.

    from schemas.tables import SCORES, write_table, read_table
    write_table(table, path, SCORES)      # validates, then writes atomically
    table = read_table(path, SCORES)      # reads, then validates

Each column is declared once here (name, type, nullability, bounds, doc); writers,
readers, dataset cards and tests all take them from this module.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from core.errors import UserError
from core.files import atomic_path
from schemas.failpoints import hit
from schemas.info import LABELS_FILE, SCENES_FILE, SCORES_DIR


class SchemaError(UserError, ValueError):
    """A table does not match its declared schema (the message names file and column)."""


@dataclass(frozen=True)
class Column:
    name: str
    type: pa.DataType
    doc: str
    nullable: bool = False
    bounds: tuple[float, float] | None = None  # inclusive, checked on non-null values
    check: Callable[[pa.ChunkedArray], str | None] | None = None  # returns a problem, or None

    def field(self) -> pa.Field:
        return pa.field(self.name, self.type, nullable=self.nullable, metadata={"doc": self.doc})


@dataclass(frozen=True)
class TableSpec:
    name: str
    columns: tuple[Column, ...]
    key: tuple[str, ...]  # columns whose combination is unique

    @property
    def schema(self) -> pa.Schema:
        return pa.schema([c.field() for c in self.columns])

    @property
    def names(self) -> list[str]:
        return [c.name for c in self.columns]

    def column(self, name: str) -> Column:
        for c in self.columns:
            if c.name == name:
                return c
        raise KeyError(name)

    def from_rows(self, rows: list[dict]) -> pa.Table:
        """Build a validated table from row dicts (keys must be exactly the columns)."""
        for i, row in enumerate(rows):
            if set(row) != set(self.names):
                missing = sorted(set(self.names) - set(row))
                extra = sorted(set(row) - set(self.names))
                raise SchemaError(f"{self.name} row {i}: missing columns {missing}, unknown columns {extra}")
        table = pa.Table.from_pylist(rows, schema=self.schema)
        self.validate(table, f"<{self.name} rows>")
        return table

    def validate(self, table: pa.Table, source: str | os.PathLike) -> None:
        """Raise SchemaError naming `source` and the column if `table` breaks the contract."""
        where = f"{source} ({self.name} table)"
        if table.schema.names != self.names:
            missing = [n for n in self.names if n not in table.schema.names]
            extra = [n for n in table.schema.names if n not in self.names]
            raise SchemaError(
                f"{where}: columns differ from schemas/tables.py: missing {missing}, unexpected {extra}"
                + ("" if missing or extra else ", order differs")
            )
        for col in self.columns:
            actual = table.schema.field(col.name).type
            if actual != col.type:
                raise SchemaError(f"{where}: column {col.name!r} has type {actual}, expected {col.type}")
            values = table.column(col.name)
            if not col.nullable and values.null_count:
                raise SchemaError(f"{where}: column {col.name!r} has {values.null_count} nulls but is not nullable")
            _check_values(values, col, where)
            problem = col.check(values) if col.check is not None else None
            if problem:
                raise SchemaError(f"{where}: column {col.name!r} {problem}")
        if self.key and table.num_rows:
            counts = table.group_by(list(self.key)).aggregate([([], "count_all")])
            dup = counts.filter(pc.greater(counts["count_all"], 1))
            if dup.num_rows:
                first = {k: dup.column(k)[0].as_py() for k in self.key}
                raise SchemaError(f"{where}: {dup.num_rows} duplicate keys {self.key}, first {first}")


def _check_values(values: pa.ChunkedArray, col: Column, where: str) -> None:
    flat = values
    while pa.types.is_list(flat.type) or pa.types.is_fixed_size_list(flat.type):
        flat = pc.list_flatten(flat)
    if not pa.types.is_floating(flat.type) and not pa.types.is_integer(flat.type):
        return
    if pa.types.is_floating(flat.type):
        nan = pc.sum(pc.cast(pc.is_nan(flat), pa.int64())).as_py() or 0
        if nan:
            raise SchemaError(f"{where}: column {col.name!r} holds {nan} NaN values")
    if col.bounds is not None and len(flat) - flat.null_count > 0:
        lo, hi = pc.min_max(flat).values()
        lo, hi = lo.as_py(), hi.as_py()
        if lo < col.bounds[0] or hi > col.bounds[1] or (isinstance(hi, float) and math.isinf(hi)):
            raise SchemaError(f"{where}: column {col.name!r} has values in [{lo}, {hi}], allowed {list(col.bounds)}")


def write_table(table: pa.Table, path: str | os.PathLike, spec: TableSpec, metadata: dict[str, str] | None = None) -> Path:
    """Validate `table` against `spec`, then write it as Parquet atomically (temp file + rename)."""
    spec.validate(table, path)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if metadata:
        merged = dict(table.schema.metadata or {})
        merged.update({k.encode(): v.encode() for k, v in metadata.items()})
        table = table.replace_schema_metadata(merged)
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp, compression="zstd")
        hit("table_write")  # crash tests: a kill here leaves only the hidden temp file
    return path


def read_table(path: str | os.PathLike, spec: TableSpec) -> pa.Table:
    """Read a Parquet file and validate it; a missing or corrupt file raises SchemaError naming it."""
    path = Path(path)
    if not path.is_file():
        raise SchemaError(f"{path}: missing {spec.name} table; rebuild the dataset version (make dataset)")
    try:
        table = pq.read_table(path)
    except (pa.ArrowException, OSError) as exc:
        raise SchemaError(f"{path}: not a readable Parquet file ({exc}); the file is corrupt, rebuild it") from exc
    spec.validate(table.replace_schema_metadata(None), path)
    return table


f32, i8, i16, i32, i64 = pa.float32(), pa.int8(), pa.int16(), pa.int32(), pa.int64()
VEC3 = pa.list_(f32, 3)
QUAT = pa.list_(f32, 4)

CELL_COLUMNS = (  # a grid cell of a scene, in every per-cell table
    Column("scene_id", i32, "Scene index (scenes.scene_id)", bounds=(0, 2**31 - 1)),
    Column("gx", i8, "Grid column, grows to the drone's right", bounds=(0, 127)),
    Column("gy", i8, "Grid row, grows upward", bounds=(0, 127)),
)
CAMERA_COLUMNS = (
    Column("cam_x", f32, "Camera position x, world (m)"),
    Column("cam_y", f32, "Camera position y, world (m)"),
    Column("cam_z", f32, "Camera position z, world (m)"),
)
OCCLUSION = Column("occlusion", f32, "Ground-truth fraction of face pixels hidden by occluders", bounds=(0, 1))

OCCLUDER = pa.struct(
    [
        pa.field("object_id", pa.string(), nullable=False),
        pa.field("position", VEC3, nullable=False),
        pa.field("quaternion", QUAT, nullable=False),
        pa.field("scale", f32, nullable=False),
    ]
)

SCENES = TableSpec(
    name="scenes",
    key=("scene_id",),
    columns=(
        Column("scene_id", i32, "Scene index, unique within the version", bounds=(0, 2**31 - 1)),
        Column("split", pa.string(), "train / val / test"),
        Column("scenario", pa.string(), "Scenario pack the scene was drawn from"),
        Column("human_id", i16, "Character number in the human pack (human_XX)", bounds=(0, 999)),
        Column("identity", i16, "Identity group of the human (near-duplicates share one)", bounds=(0, 999)),
        Column("occluders", pa.list_(OCCLUDER), "Occluding objects: id, world position (m), quaternion wxyz, scale"),
        Column("human_position", VEC3, "World position of the human's feet (m)"),
        Column("human_yaw_deg", f32, "Rotation applied about z so the human faces +x (degrees)", bounds=(-360, 360)),
        Column("face_center", VEC3, "World position of the face centre the grid is centred on (m)"),
        Column("target_occlusion", f32, "Occlusion drawn for placement, seen from the grid centre", bounds=(0, 1)),
        Column("center_occlusion", f32, "Occlusion reached at the grid centre after placement", bounds=(0, 1)),
        Column("grid_cols", i16, "Grid cells along the horizontal axis", bounds=(1, 1000)),
        Column("grid_rows", i16, "Grid cells along the vertical axis", bounds=(1, 1000)),
        Column("grid_spacing", f32, "Distance between neighbouring cells (m)", bounds=(0, 10)),
        Column("grid_distance", f32, "Distance from the grid plane to the face (m)", bounds=(0, 100)),
        Column("seed", i64, "Seed of every random draw of this scene"),
    ),
)

SCORES = TableSpec(
    name="scores",
    key=("scene_id", "gy", "gx"),
    columns=CELL_COLUMNS + CAMERA_COLUMNS + (
        Column("offset_h", f32, "Horizontal offset from the grid centre, + = drone's right (m)"),
        Column("offset_v", f32, "Vertical offset from the grid centre, + = up (m)"),
        Column("detected", pa.bool_(), "A face was detected near the projected face centre"),
        Column("det_confidence", f32, "Detector score of the chosen detection", nullable=True),
        Column("box_x0", i16, "Face box left (pixels)", nullable=True),
        Column("box_y0", i16, "Face box top (pixels)", nullable=True),
        Column("box_x1", i16, "Face box right (pixels)", nullable=True),
        Column("box_y1", i16, "Face box bottom (pixels)", nullable=True),
        Column("score", f32, "Thesis score exp(-distance to the nearest gallery embedding)", nullable=True, bounds=(0, 1)),
        Column("distance", f32, "Distance to the nearest gallery embedding", nullable=True, bounds=(0, 10)),
        Column("nearest_id", i16, "Human id of the nearest gallery embedding", nullable=True, bounds=(0, 999)),
        Column("true_distance", f32, "Distance to the nearest gallery view of the true identity", nullable=True, bounds=(0, 10)),
        Column("true_score", f32, "exp(-true_distance)", nullable=True, bounds=(0, 1)),
        Column("correct", pa.bool_(), "Rank-1 identification is the true identity", nullable=True),
        OCCLUSION,
        Column("face_pixels", i32, "Face pixels in view without occluders", bounds=(0, 2**31 - 1)),
        Column("key", pa.string(), "WebDataset sample key (null when the cell has no sample: not detected, no crop stored)", nullable=True),
    ),
)

LABEL_VECTOR = pa.list_(f32, 3)
LABEL = pa.struct([pa.field("h", LABEL_VECTOR), pa.field("v", LABEL_VECTOR)])
LABEL_CLASSES = ("negative", "none", "positive")  # h: left/none/right, v: down/none/up
LABEL_KEY_COLUMNS = CELL_COLUMNS + (Column("key", pa.string(), "WebDataset sample key of the cell"),)
LABEL_KEYS = tuple(c.name for c in LABEL_KEY_COLUMNS)  # the columns of labels.parquet that are not labels


def label_vectors(values: pa.ChunkedArray, axis: str) -> tuple[np.ndarray, np.ndarray]:
    """(probabilities (n, 3), NaN on unlabelled rows; valid mask (n,)) of one axis of a label column."""
    valid = np.concatenate([np.asarray(c.is_valid()) for c in values.chunks]) if values.chunks else np.zeros(0, bool)
    probs = np.full((len(valid), 3), np.nan)
    kept = [c.field(axis).filter(c.is_valid()) for c in values.chunks]
    if any(k.null_count for k in kept):
        raise SchemaError(f"axis {axis!r} is null in a non-null label")
    if kept and valid.any():
        probs[valid] = np.concatenate([k.flatten().to_numpy(zero_copy_only=False) for k in kept]).reshape(-1, 3)
    return probs, valid


def label_steps(values: pa.ChunkedArray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(dh, dv, valid) per row of a label column: each axis's most probable move, -1, 0 or +1 (0 on unlabelled rows)."""
    h, valid = label_vectors(values, "h")
    v, _ = label_vectors(values, "v")
    return np.nan_to_num(h).argmax(1) - 1, np.nan_to_num(v).argmax(1) - 1, valid


def _check_distributions(values: pa.ChunkedArray) -> str | None:
    """Each non-null label holds h and v, 3 probabilities in [0, 1] that sum to 1."""
    for axis in ("h", "v"):
        try:
            probs, valid = label_vectors(values, axis)
        except SchemaError as exc:
            return str(exc)
        probs = probs[valid]
        if not np.isfinite(probs).all():
            return f"axis {axis!r} holds NaN or infinite probabilities"
        if len(probs) and (probs.min() < 0 or probs.max() > 1 or np.abs(probs.sum(axis=1) - 1).max() > 1e-5):
            return f"axis {axis!r} holds vectors that are not probability distributions over {list(LABEL_CLASSES)}"
    return None


def label_spec_table(methods: list[str]) -> TableSpec:
    """Schema of labels.parquet for the given method columns (after the key columns)."""
    columns = [Column(name, LABEL, f"Labels of method {name!r}: h and v over {list(LABEL_CLASSES)}",
                      nullable=True, check=_check_distributions) for name in methods]
    return TableSpec(name="labels", key=("scene_id", "gy", "gx"), columns=LABEL_KEY_COLUMNS + tuple(columns))


def read_label_table(path: str | os.PathLike, listed: list[str] | tuple[str, ...] = ()) -> pa.Table:
    """labels.parquet validated against the schema of its own method columns; `listed` (the
    columns info.json records) must all be there."""
    path = Path(path)
    if not path.is_file():
        raise SchemaError(f"{path}: missing labels table; make it with `make labels METHOD=all`")
    try:
        names = [n for n in pq.read_schema(path).names if n not in LABEL_KEYS]
    except (pa.ArrowException, OSError) as exc:
        raise SchemaError(f"{path}: not a readable Parquet file ({exc}); delete it and rerun `make labels`") from exc
    lost = [n for n in listed if n not in names]
    if lost:
        raise SchemaError(f"{path}: lacks label columns {lost} that info.json lists; rerun `make labels METHOD={','.join(lost)}`")
    return read_table(path, label_spec_table(names))


IMAGE = pa.struct([pa.field("bytes", pa.binary()), pa.field("path", pa.string())])  # the `datasets` Image layout

IMAGES = TableSpec(
    name="images",
    key=("scene_id", "gy", "gx"),
    columns=LABEL_KEY_COLUMNS + (
        Column("score", f32, "Thesis score exp(-distance) of the cell", bounds=(0, 1)),
        OCCLUSION,
        Column("face", IMAGE, "Face crop (JPEG bytes), as in the shard's face.jpg"),
        Column("depth", IMAGE, "Depth crop (16-bit PNG, millimetres), as in the shard's depth.png"),
    ),
)

EPISODES = TableSpec(
    name="episodes",
    key=("episode", "policy", "step"),
    columns=(
        Column("episode", i32, "Episode index (same scene and start for every policy)", bounds=(0, 2**31 - 1)),
        Column("policy", pa.string(), "Policy name (model, stay, random, oracle)"),
        Column("step", i16, "Step; 0 is the start view", bounds=(0, 10_000)),
        Column("seed", i64, "Seed of the episode's scene (after any start redraws)"),
        Column("start_redraws", i16, "Placements redrawn before the start view showed a detected face", bounds=(0, 10_000)),
        Column("human_id", i16, "Target human (a validation human)", bounds=(0, 999)),
        Column("scenario", pa.string(), "Scenario pack"),
        Column("face_lost", pa.bool_(), "No face detected: the step scores 0"),
        Column("offset_h", f32, "Horizontal offset from the face-aligned start, + = drone's right (m)"),
        Column("offset_v", f32, "Vertical offset, + = up (m)"),
        *CAMERA_COLUMNS,
        OCCLUSION,
        Column("detected", pa.bool_(), "A face was detected"),
        Column("score", f32, "exp(-distance to the nearest gallery embedding); 0 when lost", bounds=(0, 1)),
        Column("true_score", f32, "exp(-distance to the true identity); 0 when lost", bounds=(0, 1)),
        Column("correct", pa.bool_(), "Rank-1 identification is right (false when lost)"),
    ),
)

REPLAY = TableSpec(
    name="replay",
    key=("policy", "start_set", "walk", "step"),
    columns=(
        Column("policy", pa.string(), "Policy name (stay, random, grid-oracle, labels:<column>, parallax, model)"),
        Column("start_set", pa.string(), "interior (every cell inside the label border) or center (the 4 centre cells)"),
        Column("walk", i32, "Walk index within the start set (same start for every policy)", bounds=(0, 2**31 - 1)),
        Column("scene_id", i32, "Scene index (scenes.scene_id)", bounds=(0, 2**31 - 1)),
        Column("start_gx", i16, "Start grid column", bounds=(0, 127)),
        Column("start_gy", i16, "Start grid row", bounds=(0, 127)),
        Column("step", i16, "Step; 0 is the start cell", bounds=(0, 10_000)),
        Column("gx", i16, "Grid column at this step", bounds=(0, 127)),
        Column("gy", i16, "Grid row at this step", bounds=(0, 127)),
        Column("detected", pa.bool_(), "A face was detected in the recorded cell"),
        Column("true_score", f32, "Recorded true-identity score exp(-d); 0 when not detected", bounds=(0, 1)),
        Column("correct", pa.bool_(), "Recorded rank-1 identification is right (false when not detected)"),
    ),
)

TABLES = {spec.name: spec for spec in (SCENES, SCORES, IMAGES, EPISODES, REPLAY)}


def check_version_tables(version) -> None:
    """Read and validate every table of a version (scenes, scores, labels): the first bad one
    raises SchemaError naming it. Commands that write into a version call this first."""
    read_table(version.file(SCENES_FILE), SCENES)
    files = version.scores_files()
    if not files:
        raise SchemaError(f"{version.path / SCORES_DIR}: no score tables; rebuild the version (make dataset)")
    for path in files:
        read_table(path, SCORES)
    if version.file(LABELS_FILE).exists() or version.info.labels:
        read_label_table(version.file(LABELS_FILE), list(version.info.labels))


def scene_splits(version) -> dict[int, str]:
    """{scene_id: split} of a dataset version, from its scenes table (the one place this map is built)."""
    scenes = read_table(version.file(SCENES_FILE), SCENES)
    return dict(zip(scenes.column("scene_id").to_pylist(), scenes.column("split").to_pylist()))


def cell_grids(table: pa.Table, values: dict[str, np.ndarray], error: type[Exception], where: str) -> tuple[np.ndarray, dict]:
    """(scene ids, {name: (scenes, rows, cols) grid}) of per-cell arrays (one entry per row of a cell table).

    The one pivot from cell rows (scene_id, gx, gy) to dense grids; `error` names `where` when a scene
    does not hold a full grid."""
    scene = table.column("scene_id").to_numpy()
    gx = table.column("gx").to_numpy().astype(np.int64)
    gy = table.column("gy").to_numpy().astype(np.int64)
    scene_ids, index = np.unique(scene, return_inverse=True)
    rows, cols = int(gy.max()) + 1, int(gx.max()) + 1
    counts = np.bincount(index, minlength=len(scene_ids))
    if (counts != rows * cols).any():
        first = int(np.argmax(counts != rows * cols))
        raise error(f"{where}: scene {int(scene_ids[first])} has {counts[first]} cells, expected a full {rows}x{cols} grid; "
                    "rebuild the version (make dataset)")
    grids = {}
    for name, array in values.items():
        grids[name] = np.zeros((len(scene_ids), rows, cols), np.asarray(array).dtype)
        grids[name][index, gy, gx] = array
    return scene_ids, grids
