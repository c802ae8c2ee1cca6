"""Training metrics: decisions, accuracy, confusion matrices, curves.

    decisions(probs)                       # (B,) class per row; soft ties count as none
    write_curves(metrics, run_dir)         # curves.png from metrics.jsonl rows
    write_confusions(confusions, run_dir)  # confusion.png, one matrix per axis
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from core.figures import pyplot, save_figure
from schemas.tables import LABEL_CLASSES

plt = pyplot()

NAMES = {"h": ("left", "none", "right"), "v": ("down", "none", "up")}


def decisions(probs: torch.Tensor, none_threshold: float = 0.0) -> torch.Tensor:
    """Class of each target row (0 negative, 1 none, 2 positive), as `policies.axis_moves` decides it."""
    from training.policies.moves import axis_moves

    return torch.from_numpy(axis_moves(probs.numpy(), none_threshold).astype(np.int64) + 1)


def confusion(predicted: torch.Tensor, target: torch.Tensor) -> np.ndarray:
    matrix = np.zeros((3, 3), dtype=np.int64)
    np.add.at(matrix, (target.numpy(), predicted.numpy()), 1)
    return matrix


def write_curves(rows: list[dict], run_dir: Path) -> Path:
    epochs = [r["epoch"] for r in rows]
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.5))
    for part in ("total", "h", "v", "depth"):
        if f"train_{part}" in rows[0]:
            axes[0].plot(epochs, [r[f"train_{part}"] for r in rows], label=f"train {part}")
            axes[0].plot(epochs, [r[f"val_{part}"] for r in rows], "--", label=f"val {part}")
    axes[0].set_xlabel("epoch")
    axes[0].set_title("loss")
    axes[0].legend(fontsize=7)
    for axis in ("h", "v"):
        axes[1].plot(epochs, [r[f"val_acc_{axis}"] for r in rows], label=f"val accuracy {axis}")
    axes[1].set_ylim(0, 1)
    axes[1].set_xlabel("epoch")
    axes[1].legend(fontsize=7)
    path = run_dir / "curves.png"
    return save_figure(fig, path)


def write_confusions(confusions: dict[str, list], run_dir: Path) -> Path:
    fig, axes = plt.subplots(1, 2, figsize=(8, 3.5))
    for ax, (axis, matrix) in zip(axes, confusions.items()):
        matrix = np.asarray(matrix)
        ax.imshow(matrix, cmap="Blues")
        for (i, j), count in np.ndenumerate(matrix):
            ax.text(j, i, str(count), ha="center", va="center", fontsize=9)
        ax.set_xticks(range(3), NAMES[axis])
        ax.set_yticks(range(3), NAMES[axis])
        ax.set_xlabel("predicted")
        ax.set_ylabel("label")
        ax.set_title(f"validation, axis {axis} ({'/'.join(LABEL_CLASSES)})", fontsize=8)
    path = run_dir / "confusion.png"
    return save_figure(fig, path)
