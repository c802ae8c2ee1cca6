"""Summaries of closed-loop episodes: per policy and step mean ± std, rank-1, face-lost rate.

    summary = summarise(table)            # pyarrow table of episodes.parquet
    write_results(summary, out_dir, title)   # results.md (unfiltered + face-lost episodes removed), curves.png
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import polars as pl
import pyarrow as pa

from core.figures import pyplot, save_figure
from core.files import write_text_atomic
from core.stats import paired_markdown, paired_rows

plt = pyplot()


def _step_stats(keep: pl.Expr) -> dict[str, pl.Expr]:
    """Per (policy, step) over the rows where `keep` holds: the numbers results.md and curves.png show."""
    def on(name: str) -> pl.Expr:
        return pl.col(name).filter(keep)

    return {"episodes": on("score").len(), "score_mean": on("score").mean(), "score_std": on("score").std(ddof=0),
            "true_score_mean": on("true_score").mean(), "rank1": on("correct").mean(), "face_lost_rate": on("face_lost").mean()}


STEP_STATS = tuple(_step_stats(pl.lit(True)))  # the names, in order


def final_scores(table: pa.Table, step: int | None = None) -> dict[str, np.ndarray]:
    """{policy: (episodes,) final score (or the score at `step`), in episode order} (unfiltered: a lost face scores 0)."""
    rows = pl.from_arrow(table.select(["episode", "policy", "step", "score"]))
    last = rows.filter(pl.col("step") == (rows["step"].max() if step is None else step)).sort("episode")
    return {name: last.filter(pl.col("policy") == name)["score"].to_numpy().astype(np.float64)
            for name in rows["policy"].unique(maintain_order=True).to_list()}


def summarise(table: pa.Table, seed: int = 0) -> dict:
    rows = pl.from_arrow(table.select(["episode", "policy", "step", "score", "true_score", "correct", "face_lost", "start_redraws"]))
    policies = rows["policy"].unique(maintain_order=True).to_list()
    first = rows.filter((pl.col("step") == 0) & (pl.col("policy") == policies[0]))  # one row per episode
    redraws = first.select(total=pl.col("start_redraws").sum(), episodes_redrawn=(pl.col("start_redraws") > 0).sum(),
                           max=pl.col("start_redraws").max(), starts_without_face=pl.col("face_lost").sum()).row(0, named=True)
    # an episode "lost the face" for a policy if any of its steps did; the filtered view drops those episodes
    rows = rows.with_columns(lost_episode=pl.col("face_lost").any().over("policy", "episode"))
    views = {"unfiltered": pl.lit(True), "face_lost_removed": ~pl.col("lost_episode")}
    by_policy = rows.group_by("policy", "step").agg(
        **{f"{view}/{name}": expr for view, keep in views.items() for name, expr in _step_stats(keep).items()},
        lost_start=(pl.col("lost_episode") & (pl.col("step") == 0)).sum()).sort("step").partition_by("policy", as_dict=True)
    summary = {"steps": int(rows["step"].max()), "episodes": rows["episode"].n_unique(), "policies": {},
               "start_redraws": {k: int(v) for k, v in redraws.items()}}
    for name in policies:
        mine = by_policy[(name,)].to_dict(as_series=False)
        entry = {view: [{"step": step, **{k: mine[f"{view}/{k}"][i] for k in STEP_STATS}}
                        for i, step in enumerate(mine["step"])] for view in views}
        entry["episodes_with_face_lost"] = int(mine["lost_start"][0])
        summary["policies"][name] = entry
    final = {n: p["unfiltered"][-1]["score_mean"] for n, p in summary["policies"].items()}
    if "stay" in final:
        summary["final_gain_over_stay"] = {n: v - final["stay"] for n, v in final.items()}
        if "oracle" in final and final["oracle"] - final["stay"] > 0:
            summary["fraction_of_oracle_gain"] = {n: (v - final["stay"]) / (final["oracle"] - final["stay"]) for n, v in final.items()}
    summary["paired"] = paired_rows(final_scores(table), seed=seed)  # every policy flew the same episodes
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
    if "media" in summary:
        media = summary["media"]
        text += ["", "## Media", "", f"The first {media['episodes']} episodes, every policy: [media/index.html]({media['index']}) "
                 "(camera videos, crop filmstrips, the policies side by side): " + ", ".join(
                     f"[episode {e}](media/episode-{e:04d}.html)" for e in range(media["episodes"])) + "."]
    if "rerun" in summary:
        text += ["", "## Rerun recording", "", f"The first {summary['rerun']['episodes']} episodes, every policy, the camera in 3D: "
                 f"[{summary['rerun']['file']}]({summary['rerun']['file']}) (open it with `rerun {summary['rerun']['file']}`)."]
    paired = paired_markdown(summary.get("paired", {}), "episodes")
    if paired:
        text += ["", "## Paired differences (all episodes, unfiltered)", ""] + paired
    write_text_atomic(out / "results.md", "\n".join(text) + "\n")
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
