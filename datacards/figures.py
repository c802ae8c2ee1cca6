"""Card figures: sample crops by occlusion level, score and occlusion histograms per split.

    from datacards.figures import card_figures
    paths = card_figures(version)      # figures/samples.png, figures/histograms.png (+ label figures if present)
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow as pa

from core.figures import pyplot, save_figure
from schemas.info import FIGURES_DIR, DatasetVersion
from schemas.samples import FACE, decode_face, read_samples
from schemas.tables import SCORES, read_table

plt = pyplot()

OCCLUSION_BINS = ((0.0, 0.05), (0.05, 0.15), (0.15, 0.3), (0.3, 0.5), (0.5, 1.01))
PER_BIN = 6


def sample_mosaic(version: DatasetVersion) -> Path | None:
    """Face crops in rows of rising ground-truth occlusion, one scene per crop (first in key order)."""
    picked: dict[int, list[tuple[dict, bytes]]] = {i: [] for i in range(len(OCCLUSION_BINS))}
    for shard in version.shard_files():
        for sample in read_samples(shard):
            row = json.loads(sample["json"])
            for i, (lo, hi) in enumerate(OCCLUSION_BINS):
                scenes = {r["scene_id"] for r, _ in picked[i]}
                if lo <= row["occlusion"] < hi and len(picked[i]) < PER_BIN and row["scene_id"] not in scenes:
                    picked[i].append((row, sample[FACE]))
        if all(len(v) == PER_BIN for v in picked.values()):
            break
    if not any(picked.values()):
        return None
    fig, axes = plt.subplots(len(OCCLUSION_BINS), PER_BIN, figsize=(1.3 * PER_BIN, 1.75 * len(OCCLUSION_BINS)), squeeze=False)
    for i, (lo, hi) in enumerate(OCCLUSION_BINS):
        for j in range(PER_BIN):
            ax = axes[i][j]
            ax.axis("off")
            if j < len(picked[i]):
                row, jpg = picked[i][j]
                ax.imshow(decode_face(jpg))
                ax.set_title(f"occ {row['occlusion']:.2f}\nscore {row['score']:.2f}", fontsize=6)
        axes[i][0].text(-0.15, 0.5, f"{lo:.2f}-{min(hi, 1):.2f}", transform=axes[i][0].transAxes, rotation=90,
                        va="center", ha="right", fontsize=7)
    fig.suptitle("face crops by ground-truth occlusion (rows) — score = exp(-d)", fontsize=9)
    return save_figure(fig, version.file(FIGURES_DIR) / "samples.png")


def histograms(version: DatasetVersion) -> Path | None:
    splits = sorted({p.name.split("-")[0] for p in version.scores_files()})
    if not splits:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.2))
    for split in splits:
        table = pa.concat_tables([read_table(p, SCORES) for p in version.scores_files(split)])
        detected = table.column("detected").to_numpy(zero_copy_only=False).astype(bool)
        score = table.column("score").to_numpy(zero_copy_only=False).astype(float)[detected]
        axes[0].hist(score, bins=np.linspace(0, 1, 41), histtype="step", density=True, label=split)
        axes[1].hist(table.column("occlusion").to_numpy(), bins=np.linspace(0, 1, 41), histtype="step", density=True, label=split)
    axes[0].set_title("score of detected cells")
    axes[1].set_title("ground-truth occlusion of all cells")
    for ax in axes:
        ax.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, version.file(FIGURES_DIR) / "histograms.png")


def card_figures(version: DatasetVersion) -> list[Path]:
    made = [p for p in (sample_mosaic(version), histograms(version)) if p is not None]
    labels = sorted(version.file(FIGURES_DIR).glob("labels_s*.png")) + sorted(version.file(FIGURES_DIR).glob("label_balance.png"))
    return made + labels
