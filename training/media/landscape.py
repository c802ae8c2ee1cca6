"""Walks on the score landscape: a scene's recorded true-score grid as a heatmap, every policy's walk from
one start drawn as arrows, the optimum's path, and the moves a label column asks for.

    walks_figure(score, detected, {"stay": (gx, gy), ...}, path, labels=(dh, dv), column="plan", title="scene 12")

Grid rows grow upwards (+v = up), columns to the drone's right, as the camera moved when it was recorded.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from core.figures import pyplot, save_figure

OPTIMUM = "grid-optimal"


def label_arrows(dh: np.ndarray, dv: np.ndarray) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, np.ndarray]]:
    """((x, y, dh, dv) of the cells whose label moves, (x, y) of those whose label stays); a value outside
    -1..1 (NO_DECISION) is no label."""
    dh, dv = (np.asarray(a, dtype=np.int64) for a in (dh, dv))  # int8 tables: abs(-128) would stay -128
    valid = (np.abs(dh) <= 1) & (np.abs(dv) <= 1)
    moving = valid & ((dh != 0) | (dv != 0))
    ys, xs = np.nonzero(moving)
    still_y, still_x = np.nonzero(valid & ~moving)
    return (xs, ys, dh[moving], dv[moving]), (still_x, still_y)


def walks_figure(score: np.ndarray, detected: np.ndarray, walks: dict[str, tuple[np.ndarray, np.ndarray]], path: Path,
                 labels: tuple[np.ndarray, np.ndarray] | None = None, column: str | None = None, title: str = "") -> Path:
    """`score`, `detected`: (rows, cols) of one scene; `walks`: {policy: (gx path, gy path)}, all from one start;
    `labels`: (dh, dv) per cell, any value outside -1..1 meaning no label."""
    plt = pyplot()
    rows, cols = score.shape
    fig, ax = plt.subplots(figsize=(7.4, 6.2))
    shown = np.where(detected, 100 * score, np.nan)
    image = ax.imshow(shown, origin="lower", cmap="viridis", interpolation="nearest",
                      vmin=np.nanmin(shown) if detected.any() else 0, vmax=np.nanmax(shown) if detected.any() else 100)
    fig.colorbar(image, ax=ax, shrink=0.85, label="recorded true-identity score (%)")
    lost_y, lost_x = np.nonzero(~detected)
    ax.scatter(lost_x, lost_y, marker="x", s=18, color="0.55", linewidths=0.8, label="no face detected")
    if labels is not None:
        (xs, ys, us, vs), (sx, sy) = label_arrows(*labels)
        ax.quiver(xs, ys, us, vs, angles="xy", scale_units="xy", scale=2.4, width=0.0035, color="white", alpha=0.75)
        ax.scatter(sx, sy, s=4, color="white", alpha=0.75)
    colours = plt.get_cmap("tab10")
    names = [n for n in walks if n != OPTIMUM] + ([OPTIMUM] if OPTIMUM in walks else [])
    for i, name in enumerate(names):
        gx, gy = (np.asarray(a, dtype=np.float64) for a in walks[name])
        shift = 0.0 if name == OPTIMUM else 0.06 * (i - (len(names) - 1) / 2)  # walks that share cells stay apart
        x, y = gx + shift, gy + shift
        style = {"color": "black", "lw": 2.6, "ls": "--"} if name == OPTIMUM else {"color": colours(i % 10), "lw": 1.6}
        ax.plot(x, y, **style, label=f"{name} (ends {100 * score[int(gy[-1]), int(gx[-1])]:.1f} %)")
        for k in range(len(x) - 1):
            if (x[k], y[k]) != (x[k + 1], y[k + 1]):
                ax.annotate("", (x[k + 1], y[k + 1]), (x[k], y[k]),
                            arrowprops={"arrowstyle": "-|>", "color": style["color"], "lw": style["lw"] * 0.7})
        ax.scatter([x[-1]], [y[-1]], s=40, color=style["color"], edgecolors="white", zorder=3)
    start = walks[names[0]]
    ax.scatter([start[0][0]], [start[1][0]], s=120, marker="*", color="red", edgecolors="white", zorder=4, label="start")
    ax.xaxis.get_major_locator().set_params(integer=True)
    ax.yaxis.get_major_locator().set_params(integer=True)
    ax.set_xlim(-0.5, cols - 0.5)
    ax.set_ylim(-0.5, rows - 0.5)
    ax.set_xlabel("grid column (+ = the drone's right)")
    ax.set_ylabel("grid row (+ = up)")
    arrows = f"; white arrows: the moves of labels `{column}` (dots: stay)" if labels is not None else ""
    ax.set_title(f"{title}\ncrosses: no face detected{arrows}; dashed: the optimum's path", fontsize=9)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.25, 1.0))
    return save_figure(fig, path)
