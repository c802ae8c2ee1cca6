"""Replay results as numbers, a table and Markdown: per policy and start set, detected starts apart.

    from training.offline.report import summarise, results_markdown, replay_table
"""


from __future__ import annotations

import numpy as np
import pyarrow as pa

from core.stats import paired_markdown, paired_rows
from schemas.tables import REPLAY
from training.offline.walks import Grids

REFERENCES = {"stay": "stay", "parallax": "parallax", "oracle": "grid-oracle"}  # paired comparisons: label -> policy


def _stats(walks: dict[str, np.ndarray], mask: np.ndarray) -> dict:
    if not mask.any():
        return {"walks": 0}
    score = walks["score"][mask]
    return {"walks": int(mask.sum()), "start_score": float(score[:, 0].mean()), "final_score": float(score[:, -1].mean()),
            "final_score_std": float(score[:, -1].std()), "score_per_step": [round(float(v), 6) for v in score.mean(0)],
            "final_face_lost": float(1 - walks["detected"][mask][:, -1].mean()),
            "final_rank1": float(walks["correct"][mask][:, -1].mean())}


def add_gains(stats: dict[str, dict]) -> dict[str, dict]:
    """Each policy's gain over stay and the fraction of the grid oracle's gain it reaches, added in place."""
    stay = stats.get("stay", {}).get("final_score")
    oracle = stats.get("grid-oracle", {}).get("final_score")
    for s in stats.values():
        if s["walks"] and stay is not None:
            s["gain_over_stay"] = s["final_score"] - stay
            if oracle is not None and oracle - stay > 0:
                s["fraction_of_oracle_gain"] = s["gain_over_stay"] / (oracle - stay)
    return stats


def add_regrets(stats: dict[str, dict], optimum: float) -> dict[str, dict]:
    """Each policy's regret against the exact optimum (the best walk's mean final score) and the grid oracle."""
    oracle = stats.get("grid-oracle", {}).get("final_score")
    for s in stats.values():
        if s["walks"]:
            s["optimum_final_score"] = optimum
            s["regret_optimum"] = optimum - s["final_score"]
            if oracle is not None:
                s["regret_oracle"] = oracle - s["final_score"]
    return stats


def summarise(results: dict[str, dict[str, dict]], start_detected: dict[str, np.ndarray], optimum: dict[str, np.ndarray],
              scenes: dict[str, np.ndarray], seed: int = 0) -> dict:
    """Per start set and start group (all / detected / undetected): each policy's stats, its gain over
    stay, the fraction of the grid-oracle's gain it reaches, its regrets against the optimum and the
    oracle, and its paired differences with stay, parallax and the oracle (bootstrap over scenes)."""
    summary = {}
    for which, by_policy in results.items():
        groups = {"all": np.ones_like(start_detected[which]), "detected": start_detected[which], "undetected": ~start_detected[which]}
        summary[which] = {}
        for group, mask in groups.items():
            stats = add_gains({name: _stats(walks, mask) for name, walks in by_policy.items()})
            if mask.any():
                add_regrets(stats, float(optimum[which][mask].mean()))
                finals = {name: walks["score"][mask][:, -1] for name, walks in by_policy.items()}
                for name, paired in paired_rows(finals, scenes[which][mask], seed, REFERENCES).items():
                    stats[name]["paired"] = paired
            summary[which][group] = stats
    return summary


def results_markdown(summary: dict, meta: dict) -> str:
    lines = [f"# Replay on recorded grids: {meta['dataset']} ({meta['split']} scenes)", "",
             f"{meta['scenes']} scenes, {meta['steps']} steps per walk; score = recorded true-identity score exp(-d), "
             "0 where no face was detected. Gain is over `stay`; the fraction is of the grid oracle's gain. Regret is "
             "the optimum's (the best walk of as many steps, by dynamic programming) or the grid oracle's mean final score "
             "minus the policy's.", ""]
    for which in summary:
        for group in ("all", "detected", "undetected"):
            stats = summary[which][group]
            if not next(iter(stats.values()))["walks"]:
                continue
            first = next(iter(stats.values()))
            lines += [f"## {which} starts, {group} ({first['walks']} walks)", "",
                      f"Optimum (best {meta['steps']}-step walk from each start): {100 * first['optimum_final_score']:.2f} %.", "",
                      "| policy | start score (%) | final score (%) | gain over stay (pts) | fraction of oracle gain | "
                      "regret: optimum (pts) | regret: oracle (pts) | face lost (final) | rank-1 (final) |",
                      "|---|---|---|---|---|---|---|---|---|"]
            for name, s in stats.items():
                frac, oracle = s.get("fraction_of_oracle_gain"), s.get("regret_oracle")
                lines.append(f"| {name} | {100 * s['start_score']:.2f} | {100 * s['final_score']:.2f} ± {100 * s['final_score_std']:.2f} | "
                             f"{100 * s.get('gain_over_stay', 0):+.2f} | {'-' if frac is None else f'{frac:.2f}'} | "
                             f"{100 * s['regret_optimum']:.2f} | {'-' if oracle is None else f'{100 * oracle:.2f}'} | "
                             f"{100 * s['final_face_lost']:.1f} % | {100 * s['final_rank1']:.1f} % |")
            lines.append("")
            paired = paired_markdown({name: s.get("paired", {}) for name, s in stats.items()}, "scenes", REFERENCES)
            lines += paired + ([""] if paired else [])
    if meta.get("agreement"):
        lines += ["## Agreement with the label columns (labelled val cells whose label moves on that axis)", "",
                  "| policy | " + " | ".join(f"{c} h / v" for c in next(iter(meta["agreement"].values()))) + " |",
                  "|---|" + "---|" * len(next(iter(meta["agreement"].values())))]
        for name, by_column in meta["agreement"].items():
            cells = [" / ".join("-" if a[axis] is None else f"{a[axis]:.3f}" for axis in ("h", "v")) for a in by_column.values()]
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
        lines.append("")
    if "rerun" in meta.get("media", {}):
        lines += ["## Rerun recording", "", f"The first {meta['media']['rerun']['scenes']} scenes' walks: "
                  f"[{meta['media']['rerun']['file']}]({meta['media']['rerun']['file']}) (open it with `rerun {meta['media']['rerun']['file']}`).", ""]
    if "index" in meta.get("media", {}):
        media = meta["media"]
        lines += ["## Media", "", f"Walks on the score landscape and the recorded crops along them, scenes "
                  f"{', '.join(str(s) for s in media['scenes'])}: [media/index.html]({media['index']}). Landscapes: "
                  + ", ".join(f"[scene {s}](media/scene-{s:04d}/walks.png)" for s in media["scenes"]) + "; a page per scene, "
                  + ", ".join(f"[scene {s}](media/scene-{s:04d}.html)" for s in media["scenes"]) + ".", ""]
    return "\n".join(lines) + "\n"


def replay_table(results: dict[str, dict[str, dict]], grids: Grids, start_cells: dict[str, np.ndarray]) -> pa.Table:
    columns: dict[str, list] = {c.name: [] for c in REPLAY.columns}
    for which, by_policy in results.items():
        start = start_cells[which]
        for name, walks in by_policy.items():
            w, steps = walks["score"].shape
            columns["policy"].append(np.full(w * steps, name, object))
            columns["start_set"].append(np.full(w * steps, which, object))
            columns["walk"].append(np.repeat(np.arange(w), steps))
            columns["scene_id"].append(np.repeat(grids.scene_ids[start[:, 0]], steps))
            columns["start_gx"].append(np.repeat(start[:, 2], steps))
            columns["start_gy"].append(np.repeat(start[:, 1], steps))
            columns["step"].append(np.tile(np.arange(steps), w))
            for k in ("gx", "gy", "detected", "correct"):
                columns[k].append(walks[k].ravel())
            columns["true_score"].append(walks["score"].ravel())
    arrays = [pa.array(np.concatenate(columns[c.name]), type=c.type) for c in REPLAY.columns]
    return pa.Table.from_arrays(arrays, schema=REPLAY.schema)
