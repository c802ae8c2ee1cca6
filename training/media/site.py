"""The HTML pages of media: per live episode (or replayed scene), the policies side by side, each one's
video and filmstrip; in replay also the walks on the score landscape.

    write_eval_site(out, summary)                      # out/media/index.html of activeface-eval --media
    write_replay_site(out, meta, scenes, policies)     # out/media/index.html of activeface-replay --media

Opens from the file system (no server); every link is relative.
"""

from __future__ import annotations

from pathlib import Path

from core.html import figure, link, table, video, write_page
from training.media.episodes import episode_folder, file_stem


def media_section(folder: str, heading: str, policies: list[str], figures: tuple[tuple[str, str], ...] = ()) -> list[str]:
    """One episode or scene: its figures, the side-by-side figure, then every policy's video and filmstrip."""
    body = [f'<h2 id="{folder}">{heading}</h2>'] + [figure(src, caption) for src, caption in figures]
    body.append(figure(f"{folder}/side-by-side.png", "every policy: crops and score per step"))
    for name in policies:
        stem = file_stem(name)
        body += [f"<h3>{name}</h3>", video(f"{folder}/{stem}.mp4", f"{name}: the view at each step", width=480),
                 figure(f"{folder}/{stem}-filmstrip.png", f"{name}: face crops, score and move per step")]
    return body


def write_eval_site(out: Path, summary: dict) -> Path:
    media = summary["media"]
    finals = {name: p["unfiltered"][-1] for name, p in summary["policies"].items()}
    rows = [[name, f"{100 * f['score_mean']:.2f}", f"{100 * f['face_lost_rate']:.1f} %"] for name, f in finals.items()
            if f["score_mean"] is not None]
    body = [f"<p>{summary['episodes']} episodes x {summary['steps']} steps on {summary['dataset']}; the first "
            f"{media['episodes']} are shown, every policy from the same start. Videos show the camera's whole view. "
            f"Score: exp(-d) to the true identity, 0 when the face is lost. {link('../results.md', 'results.md')} "
            "holds every number.</p>", "<h2>All episodes, final step</h2>", table(["policy", "final score (%)", "face lost"], rows)]
    for episode in range(media["episodes"]):
        body += media_section(episode_folder(episode), f"Episode {episode}", list(summary["policies"]))
    return write_page(out / "media" / "index.html", f"Episodes of {summary['dataset']} ({summary['scenario']})", "\n".join(body))


def write_replay_site(out: Path, meta: dict, scenes: list[tuple[int, str]], policies: list[str]) -> Path:
    """`scenes`: (scene id, folder) of each scene with media."""
    column = meta["media"].get("labels")
    body = [f"<p>Replay on the recorded {meta['split']} grids of {meta['dataset']}, {meta['steps']} steps from a centre "
            f"start; the frames are the recorded face crops. Landscape: the recorded true-identity score, every policy's "
            f"walk, the optimum's path (dashed){f' and the moves of the label column {column}' if column else ''}. "
            f"{link('../results.md', 'results.md')} holds every number.</p>"]
    for scene_id, folder in scenes:
        body += media_section(folder, f"Scene {scene_id}", policies, ((f"{folder}/walks.png", "walks on the score landscape"),))
    return write_page(out / "media" / "index.html", f"Replay walks of {meta['dataset']}", "\n".join(body))
