"""Realism report of a sweep: is the data plausible for active face recognition?

    report = realism_report(scores_table, scenes_table)
    print(format_report(report))

Per split and overall: detection rate; Spearman correlation of `score` with
`occlusion` over detected cells; rank-1 accuracy on nearly unoccluded detected cells
(occlusion < 0.05); mean score of unoccluded vs occluded detected cells.
"""

from __future__ import annotations

import numpy as np
import pyarrow as pa
from scipy.stats import spearmanr

UNOCCLUDED = 0.05
GOALS = {"spearman_score_occlusion": ("<=", -0.5), "rank1_unoccluded": (">=", 0.95)}


def _stats(scores: pa.Table) -> dict:
    detected = np.asarray(scores.column("detected").to_numpy(zero_copy_only=False), dtype=bool)
    occlusion = scores.column("occlusion").to_numpy()
    cells = len(detected)
    out = {"cells": cells, "detected": int(detected.sum()), "detection_rate": float(detected.mean()) if cells else None}
    score = np.asarray(scores.column("score").to_numpy(zero_copy_only=False), dtype=float)[detected]
    occ = occlusion[detected]
    correct = np.asarray(scores.column("correct").to_numpy(zero_copy_only=False), dtype=object)[detected].astype(bool)
    clear = occ < UNOCCLUDED
    enough_variation = len(score) > 2 and np.ptp(occ) > 0 and np.ptp(score) > 0
    out["spearman_score_occlusion"] = float(spearmanr(score, occ).statistic) if enough_variation else None
    out["rank1_unoccluded"] = float(correct[clear].mean()) if clear.any() else None
    out["rank1_all"] = float(correct.mean()) if len(correct) else None
    out["unoccluded_detected_cells"] = int(clear.sum())
    out["mean_score_unoccluded"] = float(score[clear].mean()) if clear.any() else None
    out["mean_score_occluded"] = float(score[~clear].mean()) if (~clear).any() else None
    bins = [0.0, 0.05, 0.15, 0.3, 0.5, 1.01]
    out["detection_by_occlusion"] = {
        f"{lo:.2f}-{min(hi, 1.0):.2f}": (float(detected[(occlusion >= lo) & (occlusion < hi)].mean()) if ((occlusion >= lo) & (occlusion < hi)).any() else None)
        for lo, hi in zip(bins[:-1], bins[1:])
    }
    return out


def realism_report(scores: pa.Table, scenes: pa.Table) -> dict:
    split_of = dict(zip(scenes.column("scene_id").to_pylist(), scenes.column("split").to_pylist()))
    splits = np.array([split_of[i] for i in scores.column("scene_id").to_pylist()])
    report = {"overall": _stats(scores)}
    for split in sorted(set(splits.tolist())):
        report[split] = _stats(scores.filter(pa.array(splits == split)))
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
