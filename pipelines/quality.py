"""Realism report of a sweep: is the data plausible for active face recognition?

    report = realism_report(scores_table, scenes_table)
    print(format_report(report))

Per split and overall: detection rate; Spearman correlation of `score` with
`occlusion` over detected cells; rank-1 accuracy on nearly unoccluded detected cells
(occlusion < 0.05); mean score of unoccluded vs occluded detected cells.
"""

from __future__ import annotations

import polars as pl
import pyarrow as pa

UNOCCLUDED = 0.05
GOALS = {"spearman_score_occlusion": ("<=", -0.5), "rank1_unoccluded": (">=", 0.95)}


BINS = (0.0, 0.05, 0.15, 0.3, 0.5, 1.01)  # occlusion bins of the detection rate


def _stat_exprs() -> dict[str, pl.Expr]:
    """One report's numbers as expressions: the same in a select (overall) and a group_by (per split)."""
    detected, occlusion = pl.col("detected"), pl.col("occlusion")
    clear = occlusion < UNOCCLUDED
    score, occ = pl.col("score").filter(detected), occlusion.filter(detected)
    varies = (score.len() > 2) & (occ.max() > occ.min()) & (score.max() > score.min())
    # Spearman as scipy computes it: Pearson of average ranks (polars' built-in spearman ranks otherwise, 1e-8 apart)
    spearman = pl.corr(score.rank("average"), occ.rank("average"))
    exprs = {
        "cells": pl.len(), "detected": detected.sum(), "detection_rate": detected.mean(),
        "spearman_score_occlusion": pl.when(varies).then(spearman),
        "rank1_unoccluded": pl.col("correct").filter(detected & clear).mean(),
        "rank1_all": pl.col("correct").filter(detected).mean(),
        "unoccluded_detected_cells": (detected & clear).sum(),
        "mean_score_unoccluded": pl.col("score").filter(detected & clear).mean(),
        "mean_score_occluded": pl.col("score").filter(detected & ~clear).mean(),
    }
    for lo, hi in zip(BINS[:-1], BINS[1:]):
        exprs[f"bin {lo:.2f}-{min(hi, 1.0):.2f}"] = detected.filter((occlusion >= lo) & (occlusion < hi)).mean()
    return exprs


def _report(row: dict) -> dict:
    out = {k: v for k, v in row.items() if not k.startswith("bin ") and k != "split"}
    out["cells"], out["detected"], out["unoccluded_detected_cells"] = (int(out[k]) for k in ("cells", "detected", "unoccluded_detected_cells"))
    out["detection_by_occlusion"] = {k[4:]: v for k, v in row.items() if k.startswith("bin ")}
    return out


def realism_report(scores: pa.Table, scenes: pa.Table) -> dict:
    split_of = pl.from_arrow(scenes.select(["scene_id", "split"]))
    cells = (pl.from_arrow(scores.select(["scene_id", "detected", "occlusion", "score", "correct"]))
             .with_columns(pl.col("score", "occlusion").cast(pl.Float64))  # float32 on disk: average in float64
             .join(split_of, on="scene_id", how="left"))
    exprs = _stat_exprs()
    report = {"overall": _report(cells.select(**exprs).row(0, named=True))}
    for row in cells.group_by("split").agg(**exprs).sort("split").iter_rows(named=True):
        report[row["split"]] = _report(row)
    checks = {}
    for name, (op, goal) in GOALS.items():
        value = report["overall"][name]
        checks[name] = {"goal": f"{op} {goal}", "value": value,
                        "met": value is not None and (value <= goal if op == "<=" else value >= goal)}
    report["goals"] = checks
    return report


def format_report(report: dict) -> str:
    lines = ["realism report", f"{'split':<8} {'cells':>7} {'detect':>7} {'spearman':>9} {'rank1<5%':>9} {'score<5%':>9} {'score>=5%':>9}"]

    def fmt(value, pct=False):
        if value is None:
            return "-"
        return f"{100 * value:.1f}%" if pct else f"{value:.3f}"

    for split, s in report.items():
        if split == "goals":
            continue
        lines.append(f"{split:<8} {s['cells']:>7} {fmt(s['detection_rate'], True):>7} {fmt(s['spearman_score_occlusion']):>9} "
                     f"{fmt(s['rank1_unoccluded'], True):>9} {fmt(s['mean_score_unoccluded']):>9} {fmt(s['mean_score_occluded']):>9}")
    for name, check in report["goals"].items():
        lines.append(f"goal {name} {check['goal']}: {fmt(check['value'])} -> {'met' if check['met'] else 'NOT MET'}")
    return "\n".join(lines)
