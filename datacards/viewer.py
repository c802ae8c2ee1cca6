"""A version's viewer: static HTML pages written next to the data (`<version>/viewer/`), opened from the
file system with no server: an index of the version and its scenes, and a page per scene with its
score grid, the moves of every label column, and the face and depth crops of every cell.

    from datacards.viewer import write_viewer
    index = write_viewer(open_version("data/default/latest"), scenes_per_split=24)   # viewer/index.html

`make card` writes it; the card links it. The index lists every scene in a table sortable by any column and
filterable by split, human source, text and numeric ranges (core.explorer: one script and one stylesheet
copied into viewer/assets/, the state kept in the URL). At most `scenes_per_split` scenes per split get a
page (the first in scene order), so a 750-scene version stays quick to build.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import cv2
import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from core.explorer import HEAD, Column, data_table, move_words, write_assets
from core.figures import pyplot, save_figure
from core.files import write_bytes_atomic
from core.html import figure, link, table, write_page
from labelers.figures import arrow_vectors
from schemas.info import CARD_FILE, FIGURES_DIR, SCENES_FILE, VIEWER_DIR, DatasetVersion
from schemas.samples import DEPTH, FACE, decode_depth, decode_face, encode_face, parse_key, scan_shard
from schemas.tables import LABEL_KEYS, SCENES, SCORES, label_steps, read_table

TILE = 48  # pixels per cell in the crop mosaics
MOSAIC_QUALITY = 88  # JPEG quality of the mosaics
SCENES_PER_SPLIT = 24


def scene_page(scene_id: int) -> str:
    return f"scene-{scene_id:06d}.html"


def _read_member(fh, where: tuple[int, int]) -> bytes:
    offset, size = where
    fh.seek(offset)
    return fh.read(size)


def mosaics(samples: dict[tuple[int, int], tuple[bytes, bytes]], rows: int, cols: int) -> tuple[np.ndarray, np.ndarray]:
    """(face mosaic, depth mosaic) RGB, one tile per grid cell, row 0 at the bottom (+v = up); grey: no face."""
    face = np.full((rows * TILE, cols * TILE, 3), 128, np.uint8)
    depth = np.full_like(face, 128)
    for (gy, gx), (jpg, png) in samples.items():
        top, left = (rows - 1 - gy) * TILE, gx * TILE
        face[top:top + TILE, left:left + TILE] = cv2.resize(decode_face(jpg), (TILE, TILE), interpolation=cv2.INTER_AREA)
        depth[top:top + TILE, left:left + TILE] = depth_picture(cv2.resize(decode_depth(png), (TILE, TILE), interpolation=cv2.INTER_NEAREST))
    return face, depth


def depth_picture(mm: np.ndarray) -> np.ndarray:
    """A depth crop (millimetres) as RGB: 1/depth scaled to the crop's nearest point (near bright, the far
    background dark; black: no depth)."""
    mm = mm.astype(np.float32)
    disparity = np.where(mm > 0, 1.0 / np.maximum(mm, 1.0), 0.0)
    top = float(disparity.max()) or 1.0
    coloured = cv2.applyColorMap((255 * disparity / top).astype(np.uint8), cv2.COLORMAP_INFERNO)
    coloured[mm <= 0] = 0
    return cv2.cvtColor(coloured, cv2.COLOR_BGR2RGB)


def grid_figure(scores: pa.Table, labels: pa.Table | None, rows: int, cols: int, title: str, path: Path) -> Path:
    """The scene's true-score grid (crosses: no face), and one panel per label column with its moves."""
    plt = pyplot()
    gx, gy = scores.column("gx").to_numpy(), scores.column("gy").to_numpy()
    detected = scores.column("detected").to_numpy(zero_copy_only=False).astype(bool)
    grid = np.full((rows, cols), np.nan)
    grid[gy[detected], gx[detected]] = 100 * np.nan_to_num(scores.column("true_score").to_numpy(zero_copy_only=False))[detected]
    methods = [n for n in labels.column_names if n not in LABEL_KEYS] if labels is not None else []
    fig, axes = plt.subplots(1, 1 + len(methods), figsize=(3.4 * (1 + len(methods)) + 1, 3.6), squeeze=False, layout="constrained")
    for i, ax in enumerate(axes[0]):
        image = ax.imshow(grid, origin="lower", cmap="viridis", interpolation="nearest")
        ax.scatter(gx[~detected], gy[~detected], marker="x", s=10, color="0.55", linewidths=0.7)
        ax.set_xlabel("column (+ = right)")
        ax.set_ylabel("row (+ = up)")
        if i == 0:
            ax.set_title(f"{title}: true-identity score", fontsize=8)
            continue
        name = methods[i - 1]
        dx, dy, valid = arrow_vectors(labels, name)
        lx, ly = labels.column("gx").to_numpy(), labels.column("gy").to_numpy()
        ax.quiver(lx[valid], ly[valid], dx[valid], dy[valid], color="white", angles="xy", scale_units="xy", scale=1.4, width=0.006)
        ax.set_title(f"labels: {name}", fontsize=8)
    fig.colorbar(image, ax=axes[0].tolist(), shrink=0.8, label="score (%)")
    return save_figure(fig, path, dpi=90)


def scene_table(info, scenes: pa.Table, scores: pa.Table, labels: pa.Table | None, with_page: set[int]) -> str:
    """Every scene of the version as one row (an interactive table): split, scenario, human and its source, occluders,
    occlusion, the share of cells with a face, the mean (0 where no face) and best true score, and the move each
    label column asks for at the centre cell (row rows // 2, column cols // 2)."""
    order = np.argsort(scores.column("scene_id").to_numpy(), kind="stable")
    scene_of = scores.column("scene_id").to_numpy()[order]
    detected = scores.column("detected").to_numpy(zero_copy_only=False).astype(bool)[order]
    true = np.nan_to_num(scores.column("true_score").to_numpy(zero_copy_only=False).astype(np.float64))[order] * detected
    ids, first, cells = np.unique(scene_of, return_index=True, return_counts=True)
    seen = np.add.reduceat(detected, first) if len(ids) else np.zeros(0)
    mean = np.add.reduceat(true, first) / cells if len(ids) else np.zeros(0)
    best = np.maximum.reduceat(true, first) if len(ids) else np.zeros(0)
    where = {int(i): k for k, i in enumerate(ids)}
    methods = [n for n in labels.column_names if n not in LABEL_KEYS] if labels is not None else []
    centre = {}
    if methods:
        middle = labels.filter(pc.and_(pc.equal(labels.column("gy"), info.grid.rows // 2), pc.equal(labels.column("gx"), info.grid.cols // 2)))
        for name in methods:
            dh, dv, valid = label_steps(middle.column(name))
            words = [move_words((int(a), int(b))) if ok else None for a, b, ok in zip(dh, dv, valid)]
            centre[name] = dict(zip(middle.column("scene_id").to_pylist(), words))
    source = info.assets.humans.source
    columns = [Column("scene", "scene", "number"), Column("split", "split", filter="select"),
               Column("scenario", "scenario", filter="select"), Column("human", "human", "number"),
               Column("source", "human source", filter="select"), Column("occluders", "occluders"),
               Column("occlusion", "centre occlusion", "number", "range", 2),
               Column("detected", "cells with a face (%)", "number", "range", 1),
               Column("mean", "mean true score (%)", "number", "range", 1), Column("best", "best true score (%)", "number", "range", 1),
               *[Column(f"move.{name}", f"centre move: {name}", filter="select") for name in methods]]
    rows, hrefs = [], []
    for row in scenes.sort_by("scene_id").to_pylist():
        scene_id, k = row["scene_id"], where.get(row["scene_id"])
        stats = [None, None, None] if k is None else [100 * seen[k] / cells[k], 100 * mean[k], 100 * best[k]]
        rows.append([scene_id, row["split"], row["scenario"], row["human_id"], source,
                     ", ".join(o["object_id"] for o in row["occluders"]) or "(none)", row["center_occlusion"], *stats,
                     *[centre[name].get(scene_id) for name in methods]])
        hrefs.append(scene_page(scene_id) if scene_id in with_page else None)
    return data_table("scenes", columns, rows, links={"scene": hrefs}, sort="scene")


def _scene_rows(scenes: pa.Table, per_split: int) -> list[dict]:
    picked = []
    for split in sorted(set(scenes.column("split").to_pylist())):
        mine = scenes.filter(pc.equal(scenes.column("split"), split)).sort_by("scene_id")
        picked += mine.slice(0, per_split).to_pylist()
    return picked


def chosen_crops(version: DatasetVersion, chosen: list[dict], scores: pa.Table) -> dict[int, dict[tuple[int, int], tuple[bytes, bytes]]]:
    """{scene id: {(gy, gx): (face.jpg, depth.png)}} of the chosen scenes. The shard headers say where each member
    lies, so only their bytes are read; a split's shards are read in order until every chosen scene has a sample
    for each of its cells (the sweep writes scenes in order, so this is the first few shards, not all of them)."""
    wanted = {r["scene_id"] for r in chosen}
    ids, counts = np.unique(scores.column("scene_id").to_numpy(), return_counts=True)
    cells = {int(i): int(n) for i, n in zip(ids, counts) if int(i) in wanted}
    crops: dict[int, dict[tuple[int, int], tuple[bytes, bytes]]] = {s: {} for s in wanted}
    for split in sorted({r["split"] for r in chosen}):
        mine = {r["scene_id"] for r in chosen if r["split"] == split}
        for shard in version.shard_files(split):
            with open(shard, "rb") as fh:
                for key, members in scan_shard(shard).items():
                    scene_id, gy, gx = parse_key(key)
                    if scene_id in wanted:
                        crops[scene_id][(gy, gx)] = tuple(_read_member(fh, members[m]) for m in (FACE, DEPTH))
            if all(len(crops[s]) >= cells.get(s, 0) for s in mine):
                break
    return crops


def write_viewer(version: DatasetVersion, scenes_per_split: int = SCENES_PER_SPLIT) -> Path:
    """Write viewer/ (replacing an earlier one whole: pages are built in a hidden sibling first, which a
    failure removes) and return its index.html."""
    folder = version.file(VIEWER_DIR)
    scratch = folder.with_name(f".{VIEWER_DIR}.tmp")
    shutil.rmtree(scratch, ignore_errors=True)
    try:
        _write_pages(version, scratch, scenes_per_split)
    except BaseException:
        shutil.rmtree(scratch, ignore_errors=True)
        raise
    shutil.rmtree(folder, ignore_errors=True)
    scratch.rename(folder)
    return folder / "index.html"


def _write_pages(version: DatasetVersion, scratch: Path, scenes_per_split: int) -> None:
    from labelers.store import read_labels

    info = version.info
    scenes = read_table(version.file(SCENES_FILE), SCENES)
    scores = pa.concat_tables([read_table(p, SCORES) for p in version.scores_files()])
    labels, _ = read_labels(version)
    chosen = _scene_rows(scenes, scenes_per_split)
    crops = chosen_crops(version, chosen, scores)
    rows, cols = info.grid.rows, info.grid.cols
    for row in chosen:
        scene_id = row["scene_id"]
        mine = scores.filter(pc.equal(scores.column("scene_id"), scene_id))
        mine_labels = labels.filter(pc.equal(labels.column("scene_id"), scene_id)) if labels is not None else None
        stem = f"scene-{scene_id:06d}"
        grid_figure(mine, mine_labels, rows, cols, f"scene {scene_id}", scratch / f"{stem}-grid.png")
        face, depth = mosaics(crops[scene_id], rows, cols)
        write_bytes_atomic(scratch / f"{stem}-faces.jpg", encode_face(face, MOSAIC_QUALITY))
        write_bytes_atomic(scratch / f"{stem}-depth.jpg", encode_face(depth, MOSAIC_QUALITY))
        detected = mine.column("detected").to_numpy(zero_copy_only=False).astype(bool)
        objects = ", ".join(o["object_id"] for o in row["occluders"]) or "(none)"
        facts = [["split", row["split"]], ["scenario", row["scenario"]], ["human", row["human_id"]], ["occluders", objects],
                 ["occlusion at the centre", f"{row['center_occlusion']:.2f} (drawn {row['target_occlusion']:.2f})"],
                 ["cells with a face", f"{int(detected.sum())} of {len(detected)}"], ["seed", row["seed"]]]
        body = [table(["field", "value"], facts), "<h2>Score grid and labels</h2>", figure(f"{stem}-grid.png", "true-identity score per cell; arrows: each label column's move"),
                "<h2>Crops per cell</h2>", figure(f"{stem}-faces.jpg", "face crop of every cell (grey: no face detected)"),
                figure(f"{stem}-depth.jpg", "depth crop of every cell as 1/depth, scaled per crop (bright: near)")]
        write_page(scratch / scene_page(scene_id), f"{info.name} {info.version}: scene {scene_id}", "\n".join(body), up="index.html")
    figures = sorted(version.file(FIGURES_DIR).glob("*.png"))
    body = [f"<p>{info.counts.scenes} scenes, {info.counts.cells:,} cells, {info.counts.detected:,} with a face. "
            f"The {link('../' + CARD_FILE, 'dataset card')} has the provenance, licences and statistics. Click a column to "
            f"sort by it; the filters and the order are kept in the page's address, so a view can be shared as a link. "
            f"The first {scenes_per_split} scenes of each split have a page with their grids and crops.</p>",
            "<h2>Scenes</h2>", scene_table(info, scenes, scores, labels, {r["scene_id"] for r in chosen})]
    if figures:
        body += ["<h2>Card figures</h2>"] + [figure(f"../{FIGURES_DIR}/{p.name}", p.stem) for p in figures]
    write_assets(scratch)
    write_page(scratch / "index.html", f"{info.name} {info.version}", "\n".join(body), head=HEAD)
