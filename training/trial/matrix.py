"""The experiment matrix: one row per trial (and per on-policy iteration), kept as JSON lines and Markdown.

    add_row(Path("runs/trials/matrix"), Path("runs/trials/rgbd-value-s0"), record)   # -> matrix.jsonl, matrix.md

A rerun of the same trial folder replaces its rows. The Markdown table shows, for the detected
interior starts of the val grids, the gain over stay and the paired differences (95 % bootstrap over
scenes) with parallax and the grid oracle, and the same difference with parallax from the centre
starts (what the live episodes start from).
"""

from __future__ import annotations

import json
from pathlib import Path

from core.files import write_text_atomic


def _ci(d: dict | None) -> str:
    if not d:
        return "-"
    if "low" not in d:  # a mean without an interval (seeds pooled)
        return f"{100 * d['mean']:+.2f}"
    return f"{100 * d['mean']:+.2f} [{100 * d['low']:+.2f}, {100 * d['high']:+.2f}]"


def inputs_text(inputs: list[str]) -> str:
    """'rgb+depth+cell' for the crops and every cell feature; the names joined otherwise."""
    from schemas.inputs import CELL, CELL_FEATURES

    names = list(inputs)
    if all(n in names for n in CELL_FEATURES):
        names = [n for n in names if n not in CELL_FEATURES] + [CELL]
    return "+".join(names)


def rows_of(trial: Path, record: dict) -> list[dict]:
    s = record["settings"]
    a = s["args"]
    return [{"trial": str(trial), "dataset": record["dataset"], "inputs": inputs_text(a["inputs"]), "size": "x".join(map(str, a["size"])),
             "target": a["target"], "lost": a["acts_when_lost"], "seed": s["seed"], "epochs": s["epochs"], "iteration": it["iteration"],
             "samples": it["samples"], "seconds": record["seconds"], "replay": {k: v for k, v in it.items() if isinstance(v, dict)},
             "baselines": record["baselines"]} for it in record["iterations"]]


def markdown(rows: list[dict]) -> str:
    lines = ["# Trial matrix", "", "Replay on the val grids of each trial's version. Gains and paired differences in score points; "
             "intervals are 95 % bootstrap over scenes. `center − parallax` is from the detected centre starts (as live).", "",
             "| trial | version | inputs | size | target | lost | seed | iteration | samples | gain over stay | grid oracle's gain | "
             "− parallax | − grid oracle | center − parallax | trial s |", "|---" * 15 + "|"]
    for r in rows:
        d = r["replay"]["interior_detected"]
        c = r["replay"]["center_detected"]
        oracle = r["baselines"]["interior_detected"]["grid-oracle"]["gain_over_stay"]
        lines.append(f"| {Path(r['trial']).name} | {r['dataset']} | {r['inputs']} | {r['size']} | {r['target']} | {'yes' if r['lost'] else 'no'} | "
                     f"{r['seed']} | {r['iteration']} | {r['samples']} | {100 * d['gain_over_stay']:+.2f} | {100 * oracle:+.2f} | "
                     f"{_ci(d['paired'].get('parallax'))} | {_ci(d['paired'].get('oracle'))} | {_ci(c['paired'].get('parallax'))} | "
                     f"{r['seconds']:.0f} |")
    return "\n".join(lines) + "\n"


def add_row(matrix: Path, trial: Path, record: dict) -> None:
    jsonl = matrix.with_suffix(".jsonl")
    kept = [json.loads(line) for line in jsonl.read_text().splitlines() if line.strip()] if jsonl.is_file() else []
    kept = [r for r in kept if r["trial"] != str(trial)] + rows_of(trial, record)
    jsonl.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(jsonl, "".join(json.dumps(r, sort_keys=True) + "\n" for r in kept))
    write_text_atomic(matrix.with_suffix(".md"), markdown(kept))


def _centre_parallax(replay: dict, score: str) -> dict | None:
    """A replay dict's paired difference from parallax on the detected centre starts, by the true or the nearest score."""
    group = replay if score == "true" else replay.get("nearest", {})
    return group.get("center_detected", {}).get("paired", {}).get("parallax")


def _baseline_replay(baselines: dict, name: str) -> dict:
    """A baseline policy's numbers of a trial's `baselines`, laid out as a model's replay dict."""
    return {"center_detected": baselines["center_detected"].get(name, {}),
            "nearest": {"center_detected": baselines.get("nearest", {}).get("center_detected", {}).get(name, {})}}


def agreement_markdown(compare: dict, replays: dict[str, dict], baselines: dict) -> str:
    """Does replay predict live? Per policy, its replay difference from parallax (detected centre starts of the val
    grids, true and nearest-gallery score) beside its live paired 95 % interval (`compare`: activeface-compare's
    summary.json). `replays`: {live policy name: a trial iteration's replay dict}; `baselines`: a trial's baselines.
    A pooled name of the comparison (`--seeds`) gets the mean of its members' replay differences."""
    rows = []
    for name, live in compare["paired"].items():
        versus = live.get("parallax")
        if versus is None:
            continue
        members = compare.get("seeds", {}).get(name, {}).get("members")
        if members and all(m in replays for m in members):
            true, near = ({"mean": sum(_centre_parallax(replays[m], score)["mean"] for m in members) / len(members)}
                          for score in ("true", "nearest"))
        else:
            replay = replays.get(name) or _baseline_replay(baselines, {"oracle": "grid-oracle"}.get(name, name))
            true, near = (_centre_parallax(replay, score) for score in ("true", "nearest"))
        inside = [None if d is None else versus["low"] <= d["mean"] <= versus["high"] for d in (true, near)]
        rows.append(f"| {name} | {_ci(versus)} | {_ci(true)} | {'-' if inside[0] is None else 'yes' if inside[0] else 'no'} | "
                    f"{_ci(near)} | {'-' if inside[1] is None else 'yes' if inside[1] else 'no'} |")
    return "\n".join(["| policy | live − parallax (95 % CI) | replay − parallax (true score) | inside | replay − parallax "
                      "(nearest score, as live) | inside |", "|---|---|---|---|---|---|"] + rows) + "\n"


def write_agreement(compare_dir: Path, trials: dict[str, Path], out: Path) -> str:
    """agreement_markdown of an `activeface-compare` folder and the trials it flew ({live name: trial folder}), each
    trial's last iteration replayed, the baselines those of the first; written to `out` and returned."""
    compare = json.loads((Path(compare_dir) / "summary.json").read_text())
    records = {name: json.loads((Path(folder) / "trial.json").read_text()) for name, folder in trials.items()}
    if not records:
        raise ValueError("write_agreement needs at least one trial folder")
    replays = {name: record["iterations"][-1] for name, record in records.items()}
    text = agreement_markdown(compare, replays, next(iter(records.values()))["baselines"])
    write_text_atomic(Path(out), text)
    return text
