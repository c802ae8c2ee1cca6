"""The HTML pages of media: an interactive index, and a page per live episode (or replayed scene) with a step
scrubber that moves every policy in lockstep, then each policy's video and filmstrip; in replay also the walks on
the score landscape.

    write_eval_site(out, summary, episodes_table)               # out/media/index.html + episode-<nnnn>.html (activeface-eval --media)
    write_replay_site(out, meta, scenes, policies)     # out/media/index.html + scene-<nnnn>.html (activeface-replay --media)

The evaluation's index has one row per episode and policy (sortable, filterable, the filter kept in the URL) and
a view of the episodes where one policy ended below another. Opens from the file system (no server, no network:
core.explorer's script and stylesheet are copied into media/assets/); every link is relative.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import polars as pl
import pyarrow as pa

from core.explorer import HEAD, Column, data_table, lost_view, scrubber, write_assets
from core.html import Markup, esc, figure, link, table, video, write_page
from training.media.episodes import STEPS_FILE, episode_folder, file_stem


def media_page(folder: Path, name: str, title: str, policies: list[str], figures: tuple[tuple[str, str], ...] = ()) -> Path:
    """`folder`/`name`.html: the step scrubber (from `name`/steps.json, which EpisodeMedia writes), the episode's
    or scene's figures, the side-by-side figure, then every policy's video and filmstrip."""
    body = []
    steps = folder / name / STEPS_FILE
    if steps.is_file():
        data = json.loads(steps.read_text())
        body += ["<h2>Step by step</h2>", "<p>Drag the slider or press ← / → to step every policy at once: its view, its "
                 "crops, its score on the curve and its place on the map.</p>",
                 scrubber(data["policies"], data["steps"], data.get("landscape"), data.get("axes"))]
    body += [figure(f"{name}/{src}", caption) for src, caption in figures]
    body.append(figure(f"{name}/side-by-side.png", "every policy: crops and score per step"))
    for policy in policies:
        stem = file_stem(policy)
        body += [f"<h2>{esc(policy)}</h2>", video(f"{name}/{stem}.mp4", f"{policy}: the view at each step", width=480),
                 figure(f"{name}/{stem}-filmstrip.png", f"{policy}: face crops, score and move per step")]
    return write_page(folder / f"{name}.html", title, "\n".join(body), up="index.html", head=HEAD)


def episode_rows(table: pa.Table) -> pl.DataFrame:
    """One row per episode and policy: start and final score, gain over stay (over the start when stay did not
    fly), whether the face was lost at any step, start redraws."""
    rows = pl.from_arrow(table.select(["episode", "policy", "step", "score", "face_lost", "start_redraws"]))
    last = rows["step"].max()
    out = rows.group_by("episode", "policy", maintain_order=True).agg(
        start=pl.col("score").filter(pl.col("step") == 0).first(), final=pl.col("score").filter(pl.col("step") == last).first(),
        lost=pl.col("face_lost").any(), redraws=pl.col("start_redraws").first())
    if "stay" in out["policy"].to_list():
        stay = out.filter(pl.col("policy") == "stay").select("episode", stay=pl.col("final"))
        out = out.join(stay, on="episode", how="left").with_columns(gain=pl.col("final") - pl.col("stay"))
    else:
        out = out.with_columns(gain=pl.col("final") - pl.col("start"))
    return out.sort("episode", maintain_order=True)


def write_eval_site(out: Path, summary: dict, episodes_table: pa.Table) -> Path:
    """The media of `activeface-eval --media`: a page per episode with media, and the index of every episode."""
    media, folder = summary["media"], out / "media"
    policies = list(summary["policies"])
    for episode in range(media["episodes"]):
        media_page(folder, episode_folder(episode), f"Episode {episode} of {summary['dataset']}", policies)
    write_assets(folder)
    rows = episode_rows(episodes_table)
    has_page = lambda e: f"{episode_folder(e)}.html" if e < media["episodes"] else None  # noqa: E731
    reference = "stay" if "stay" in policies else "start"
    columns = [Column("episode", "episode", "number"), Column("policy", "policy", filter="select"),
               Column("final", "final score (%)", "number", "range", 1), Column("gain", f"gain over {reference} (points)", "number", "range", 1),
               Column("lost", "face lost", filter="select"), Column("redraws", "start redraws", "number", "range")]
    cells = [[r["episode"], r["policy"], 100 * r["final"], 100 * r["gain"], "yes" if r["lost"] else "no", r["redraws"]]
             for r in rows.iter_rows(named=True)]
    episodes = sorted(set(rows["episode"].to_list()))
    finals = {p: rows.filter(pl.col("policy") == p).sort("episode")["final"].to_list() for p in policies}
    a = "model" if "model" in policies else policies[0]
    b = next((p for p in ("parallax", "oracle", "stay") if p in policies and p != a), policies[-1])
    means = {name: p["unfiltered"][-1] for name, p in summary["policies"].items()}
    body = [f"<p>{summary['episodes']} episodes x {summary['steps']} steps on {summary['dataset']}, every policy from the same "
            f"start; the first {media['episodes']} have a page with a step scrubber, videos and filmstrips. Score: exp(-d) to the "
            f"nearest gallery face, 0 when the face is lost. Click a column to sort; the filters are kept in the page's address. "
            f"{link('../results.md', 'results.md')} holds every number.</p>",
            "<h2>Where one policy lost to another</h2>",
            lost_view(policies, episodes, finals, [has_page(e) for e in episodes], a, b),
            "<h2>Every episode and policy</h2>",
            data_table("episodes", columns, cells, links={"episode": [has_page(r[0]) for r in cells]}, sort="episode"),
            f"<h2>All {summary['episodes']} episodes, final step</h2>",
            table(["policy", "final score (%)", "face lost"], [[n, f"{100 * f['score_mean']:.2f}", f"{100 * f['face_lost_rate']:.1f} %"]
                                                              for n, f in means.items() if f["score_mean"] is not None])]
    return write_page(folder / "index.html", f"Episodes of {summary['dataset']} ({summary['scenario']})", "\n".join(body), head=HEAD)


def write_replay_site(out: Path, meta: dict, scenes: list[tuple[int, str]], policies: list[str]) -> Path:
    """`scenes`: (scene id, folder) of each scene with media."""
    column, folder = meta["media"].get("labels"), out / "media"
    rows = []
    for scene_id, name in scenes:
        media_page(folder, name, f"Scene {scene_id} of {meta['dataset']}: replay", policies,
                   (("walks.png", "walks on the score landscape"),))
        rows.append([Markup(link(f"{name}.html", f"scene {scene_id}")), Markup(figure(f"{name}/walks.png", "walks", width=360))])
    write_assets(folder)
    body = [f"<p>Replay on the recorded {meta['split']} grids of {meta['dataset']}, {meta['steps']} steps from the start "
            f"nearest the centre that shows a face; the frames are the recorded face crops. Each scene's page steps every policy "
            f"at once along its walk. Landscape: the recorded true-identity score, every policy's "
            f"walk, the optimum's path (dashed){f' and the moves of the label column {column}' if column else ''}. "
            f"{link('../results.md', 'results.md')} holds every number.</p>"]
    steps = {scene_id: folder / name / STEPS_FILE for scene_id, name in scenes}
    if all(p.is_file() for p in steps.values()) and scenes:
        finals = {scene_id: {p["name"]: p["score"][-1] for p in json.loads(path.read_text())["policies"]} for scene_id, path in steps.items()}
        columns = [Column("scene", "scene", "number"), *[Column(p, f"{p}: final (%)", "number", "range", 1) for p in policies]]
        cells = [[scene_id, *[100 * finals[scene_id].get(p, np.nan) for p in policies]] for scene_id, _ in scenes]
        body += ["<h2>Final score of every walk drawn</h2>",
                 data_table("scenes", columns, cells, links={"scene": [f"{name}.html" for _, name in scenes]}, sort="scene")]
    body += ["<h2>Walks</h2>", table(["scene", "walks"], rows)]
    return write_page(folder / "index.html", f"Replay walks of {meta['dataset']}", "\n".join(body), head=HEAD)
