"""The HTML pages of media: an index, and a page per live episode (or replayed scene) with the policies
side by side and each one's video and filmstrip; in replay also the walks on the score landscape.

    write_eval_site(out, summary, finals)              # out/media/index.html + episode-<nnnn>.html (activeface-eval --media)
    write_replay_site(out, meta, scenes, policies)     # out/media/index.html + scene-<nnnn>.html (activeface-replay --media)

Opens from the file system (no server); every link is relative.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from core.html import Markup, esc, figure, link, table, video, write_page
from training.media.episodes import episode_folder, file_stem


def media_page(folder: Path, name: str, title: str, policies: list[str], figures: tuple[tuple[str, str], ...] = ()) -> Path:
    """`folder`/`name`.html: an episode's or scene's figures, the side-by-side figure, then every policy's
    video and filmstrip (the files EpisodeMedia wrote into `folder`/`name`/)."""
    body = [figure(f"{name}/{src}", caption) for src, caption in figures]
    body.append(figure(f"{name}/side-by-side.png", "every policy: crops and score per step"))
    for policy in policies:
        stem = file_stem(policy)
        body += [f"<h2>{esc(policy)}</h2>", video(f"{name}/{stem}.mp4", f"{policy}: the view at each step", width=480),
                 figure(f"{name}/{stem}-filmstrip.png", f"{policy}: face crops, score and move per step")]
    return write_page(folder / f"{name}.html", title, "\n".join(body), up="index.html")


def write_eval_site(out: Path, summary: dict, finals: dict[str, np.ndarray]) -> Path:
    """`finals`: {policy: (episodes,) final score} (live.report.final_scores)."""
    media, folder = summary["media"], out / "media"
    policies = list(summary["policies"])
    rows = []
    for episode in range(media["episodes"]):
        name = episode_folder(episode)
        media_page(folder, name, f"Episode {episode} of {summary['dataset']}", policies)
        rows.append([Markup(link(f"{name}.html", f"episode {episode}"))] + [f"{100 * finals[p][episode]:.1f}" for p in policies])
    means = {name: p["unfiltered"][-1] for name, p in summary["policies"].items()}
    body = [f"<p>{summary['episodes']} episodes x {summary['steps']} steps on {summary['dataset']}; the first "
            f"{media['episodes']} have a page, every policy from the same start. Videos show the camera's whole view. "
            f"Score: exp(-d) to the true identity, 0 when the face is lost. {link('../results.md', 'results.md')} "
            "holds every number.</p>", "<h2>Episodes with media: final score (%)</h2>", table(["episode", *policies], rows),
            f"<h2>All {summary['episodes']} episodes, final step</h2>",
            table(["policy", "final score (%)", "face lost"], [[n, f"{100 * f['score_mean']:.2f}", f"{100 * f['face_lost_rate']:.1f} %"]
                                                              for n, f in means.items() if f["score_mean"] is not None])]
    return write_page(folder / "index.html", f"Episodes of {summary['dataset']} ({summary['scenario']})", "\n".join(body))


def write_replay_site(out: Path, meta: dict, scenes: list[tuple[int, str]], policies: list[str]) -> Path:
    """`scenes`: (scene id, folder) of each scene with media."""
    column, folder = meta["media"].get("labels"), out / "media"
    rows = []
    for scene_id, name in scenes:
        media_page(folder, name, f"Scene {scene_id} of {meta['dataset']}: replay", policies,
                   (("walks.png", "walks on the score landscape"),))
        rows.append([Markup(link(f"{name}.html", f"scene {scene_id}")), Markup(figure(f"{name}/walks.png", "walks", width=360))])
    body = [f"<p>Replay on the recorded {meta['split']} grids of {meta['dataset']}, {meta['steps']} steps from the start "
            f"nearest the centre that shows a face; the frames are the recorded face crops. Landscape: the recorded true-identity score, every policy's "
            f"walk, the optimum's path (dashed){f' and the moves of the label column {column}' if column else ''}. "
            f"{link('../results.md', 'results.md')} holds every number.</p>", table(["scene", "walks"], rows)]
    return write_page(folder / "index.html", f"Replay walks of {meta['dataset']}", "\n".join(body))
