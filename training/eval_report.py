"""Summaries of closed-loop episodes: per policy and step mean ± std, rank-1, face-lost rate.

    summary = summarise(table)            # pyarrow table of episodes.parquet
    write_results(summary, out_dir)       # results.md (unfiltered + face-lost episodes removed), curves.png
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa

from core.figures import pyplot, save_figure

plt = pyplot()


def _per_step(rows: dict[str, np.ndarray], mask: np.ndarray, steps: int) -> list[dict]:
    out = []
    for step in range(steps + 1):
        at = mask & (rows["step"] == step)
        score, true = rows["score"][at], rows["true_score"][at]
        out.append({"step": step, "episodes": int(at.sum()),
                    "score_mean": float(score.mean()) if at.any() else None, "score_std": float(score.std()) if at.any() else None,
                    "true_score_mean": float(true.mean()) if at.any() else None,
                    "rank1": float(rows["correct"][at].mean()) if at.any() else None,
                    "face_lost_rate": float(rows["face_lost"][at].mean()) if at.any() else None})
    return out


def summarise(table: pa.Table) -> dict:
    rows = {c: np.asarray(table.column(c).to_numpy(zero_copy_only=False)) for c in
            ("episode", "policy", "step", "score", "true_score", "correct", "face_lost", "start_redraws")}
    steps = int(rows["step"].max())
    policies = list(dict.fromkeys(rows["policy"].tolist()))
    first = (rows["step"] == 0) & (rows["policy"] == policies[0])  # one row per episode
    summary = {"steps": steps, "episodes": int(len(np.unique(rows["episode"]))), "policies": {},
               "start_redraws": {"total": int(rows["start_redraws"][first].sum()),
                                 "episodes_redrawn": int((rows["start_redraws"][first] > 0).sum()),
                                 "max": int(rows["start_redraws"][first].max()),
                                 "starts_without_face": int(rows["face_lost"][first].sum())}}
    for name in policies:
        mine = rows["policy"] == name
        lost_episodes = set(rows["episode"][mine & rows["face_lost"]].tolist())
        kept = mine & ~np.isin(rows["episode"], list(lost_episodes))
        summary["policies"][name] = {
            "unfiltered": _per_step(rows, mine, steps),
            "face_lost_removed": _per_step(rows, kept, steps),
            "episodes_with_face_lost": len(lost_episodes),
        }
    final = {n: p["unfiltered"][-1]["score_mean"] for n, p in summary["policies"].items()}
    if "stay" in final:
        summary["final_gain_over_stay"] = {n: v - final["stay"] for n, v in final.items()}
        if "oracle" in final and final["oracle"] - final["stay"] > 0:
            summary["fraction_of_oracle_gain"] = {n: (v - final["stay"]) / (final["oracle"] - final["stay"]) for n, v in final.items()}
    return summary


def _table(summary: dict, view: str) -> str:
    lines = ["| policy | step 0 score (%) | final score (%) | gain over stay (pts) | fraction of oracle gain | final rank-1 | "
             "face lost (final) | episodes |", "|---|---|---|---|---|---|---|---|"]
    final = {n: p[view][-1]["score_mean"] for n, p in summary["policies"].items()}
    stay, oracle = final.get("stay"), final.get("oracle")
    for name, p in summary["policies"].items():
        first, last = p[view][0], p[view][-1]
        if last["score_mean"] is None:
            lines.append(f"| {name} | - | - | - | - | - | - | 0 |")
            continue
        gain = "-" if stay is None else f"{100 * (last['score_mean'] - stay):+.2f}"
        frac = "-" if stay is None or oracle is None or oracle - stay <= 0 else f"{(last['score_mean'] - stay) / (oracle - stay):.2f}"
        lines.append(f"| {name} | {100 * first['score_mean']:.2f} ± {100 * first['score_std']:.2f} | "
                     f"{100 * last['score_mean']:.2f} ± {100 * last['score_std']:.2f} | {gain} | {frac} | {100 * last['rank1']:.1f} % | "
                     f"{100 * last['face_lost_rate']:.1f} % | {last['episodes']} |")
    return "\n".join(lines)


def write_results(summary: dict, out: Path, title: str) -> list[Path]:
    gain = summary.get("final_gain_over_stay", {})
    frac = summary.get("fraction_of_oracle_gain", {})
    redraws = summary["start_redraws"]
    text = [f"# {title}", "", f"{summary['episodes']} episodes x {summary['steps']} steps; score = exp(-d) to the nearest gallery "
            "embedding (right or wrong identity), 0 when the face is lost.", "",
            f"Start redraws: {redraws['total']} placements redrawn in {redraws['episodes_redrawn']} episodes (at most "
            f"{redraws['max']} in one) so that the start view shows a face; {redraws['starts_without_face']} episodes start "
            "without one.", "", "## All episodes (unfiltered)", "",
            _table(summary, "unfiltered"), "",
            "## Face-lost episodes removed (each policy: episodes in which it never lost the face)", "",
            _table(summary, "face_lost_removed"), ""]
    if gain:
        text += ["Final gain over `stay`: " + ", ".join(f"{n} {100 * g:+.2f} pts" for n, g in gain.items()) + "."]
    if frac:
        text += ["Fraction of the oracle's gain reached: " + ", ".join(f"{n} {f:.2f}" for n, f in frac.items()) + "."]
    (out / "results.md").write_text("\n".join(text) + "\n")
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for name, p in summary["policies"].items():
        steps = [r["step"] for r in p["unfiltered"]]
        mean = np.array([r["score_mean"] for r in p["unfiltered"]])
        std = np.array([r["score_std"] for r in p["unfiltered"]])
        ax.plot(steps, 100 * mean, marker="o", label=name)
        ax.fill_between(steps, 100 * (mean - std), 100 * (mean + std), alpha=0.15)
    ax.set_xlabel("step")
    ax.set_ylabel("verification score (%)")
    ax.set_title(title, fontsize=9)
    ax.legend()
    return [out / "results.md", save_figure(fig, out / "curves.png")]
