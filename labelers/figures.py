"""Label figures: score heatmaps with each method's arrows, and class balance per split.

    from labelers.figures import write_label_figures
    paths = write_label_figures(version, labels_table, scores_table, scenes=3)   # 3 heatmaps + label balance

Arrows point along (h_positive - h_negative, v_positive - v_negative): right/up is +.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from core.figures import pyplot, save_figure
from labelers.engine import score_grids
from schemas.info import FIGURES_DIR, DatasetVersion
from schemas.tables import LABEL_KEYS, label_vectors

plt = pyplot()

KEYS = LABEL_KEYS


def arrow_vectors(labels: pa.Table, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(dx, dy, valid) per label row: p(positive) - p(negative) on each axis, right/up +."""
    h, valid = label_vectors(labels.column(name), "h")
    v, _ = label_vectors(labels.column(name), "v")
    return h[:, 2] - h[:, 0], v[:, 2] - v[:, 0], valid


def heatmap_figure(version: DatasetVersion, labels: pa.Table, scores: pa.Table, scene_id: int) -> Path:
    grids = score_grids(scores.filter(pc.equal(scores.column("scene_id"), scene_id)))
    methods = [n for n in labels.column_names if n not in KEYS]
    rows = labels.filter(pc.equal(labels.column("scene_id"), scene_id))
    gx, gy = rows.column("gx").to_numpy(), rows.column("gy").to_numpy()
    fig, axes = plt.subplots(1, len(methods), figsize=(3.6 * len(methods), 3.6), squeeze=False, layout="constrained")
    for ax, name in zip(axes[0], methods):
        image = ax.imshow(grids.scores[0], origin="lower", cmap="viridis", vmin=0, vmax=1)
        dx, dy, valid = arrow_vectors(rows, name)
        longest = float(np.hypot(dx[valid], dy[valid]).max()) if valid.any() else 0.0
        norm = 0.9 / longest if longest > 0 else 1.0  # longest arrow = 0.9 cells, so soft labels stay visible
        ax.quiver(gx[valid], gy[valid], norm * dx[valid], norm * dy[valid], color="white", angles="xy",
                  scale_units="xy", scale=1, width=0.006)
        ax.set_title(f"{name} — scene {scene_id} (x{norm:.1f})", fontsize=9)
        ax.set_xlabel("gx (drone right →)")
        ax.set_ylabel("gy (up ↑)")
    fig.colorbar(image, ax=axes[0].tolist(), shrink=0.8, label="score (white: no face detected)")
    return save_figure(fig, version.file(FIGURES_DIR) / f"labels_s{scene_id:06d}.png")


def balance_figure(version: DatasetVersion, methods: list[str]) -> Path | None:
    balance = {n: version.info.labels[n].class_balance for n in methods}
    splits = sorted({s for b in balance.values() for s in b})
    if not splits:
        return None  # no labelled cell (e.g. a grid smaller than twice the border)
    fig, axes = plt.subplots(len(splits), 2, figsize=(9, 2.6 * len(splits)), squeeze=False)
    colours = {"negative": "#4477aa", "none": "#bbbbbb", "positive": "#ee6677"}
    for r, split in enumerate(splits):
        for c, axis in enumerate(("h", "v")):
            ax = axes[r][c]
            bottom = np.zeros(len(methods))
            for cls, colour in colours.items():
                values = np.array([balance[m].get(split, {}).get(axis, {}).get(cls, 0.0) for m in methods])
                ax.bar(methods, values, bottom=bottom, color=colour, label=cls)
                bottom += values
            ax.set_ylim(0, 1)
            ax.set_title(f"{split}: {'horizontal (left/none/right)' if axis == 'h' else 'vertical (down/none/up)'}")
    axes[0][1].legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    return save_figure(fig, version.file(FIGURES_DIR) / "label_balance.png")


def write_label_figures(version: DatasetVersion, labels: pa.Table, scores: pa.Table, scenes: int = 3) -> list[Path]:
    """Heatmaps of the first few scenes of each split that have labels, plus the class balance."""
    labelled = sorted(set(labels.column("scene_id").to_pylist()))
    paths = [heatmap_figure(version, labels, scores, s) for s in labelled[:scenes]]
    balance = balance_figure(version, [n for n in labels.column_names if n not in KEYS])
    return paths + ([balance] if balance else [])
