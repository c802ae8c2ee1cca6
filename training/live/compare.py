"""Paired comparison of policies flown in separate live evaluations of the same episodes (what activeface-compare runs).

    from training.live.compare import compare
    summary, markdown = compare(["runs/baselines/eval", "s0=runs/s0/eval:model"], seeds=[], bootstrap_seed=0)

`merge` reads the sources and checks they flew the same episodes; `pool_seeds` adds the
per-episode mean of each `NAME=A,B,C` group; `results_markdown` is the table the command writes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from core.errors import ArgumentError
from core.files import read_text, strict_json
from core.stats import paired_markdown, paired_rows

SAME = ("dataset", "seed", "start", "steps", "episodes", "scenario", "step_size")  # what makes two evaluations the same episodes


def read_source(text: str) -> tuple[dict[str, np.ndarray], dict, str]:
    """({name: finals}, summary, folder) of one `DIR` or `NAME=DIR:POLICY` argument."""
    import polars as pl
    import pyarrow as pa
    import pyarrow.parquet as pq

    from training.live.report import final_scores  # plots: imported when used, not for --help

    name, _, rest = text.rpartition("=") if "=" in text else ("", "", text)
    folder, colon, policy = rest.rpartition(":") if name else (rest, "", "")
    if name and not (colon and folder and policy):
        raise ArgumentError(f"{text!r}: write NAME=DIR:POLICY (e.g. plan-s0=runs/plan-s0/eval:model) or a plain DIR")
    path = Path(folder)
    for file in ("episodes.parquet", "summary.json"):
        if not (path / file).is_file():
            raise ArgumentError(f"{path / file} is missing; pass an evaluation folder written by activeface-eval --out")
    fix = "pass an evaluation folder written by activeface-eval --out (or evaluate again)"
    try:
        summary = strict_json(read_text(path / "summary.json", ArgumentError, "summary"))
    except ValueError as exc:  # JSONDecodeError included
        raise ArgumentError(f"{path / 'summary.json'} is not valid JSON ({exc}); {fix}") from exc
    if not isinstance(summary, dict):
        raise ArgumentError(f"{path / 'summary.json'} holds a {type(summary).__name__}, not an evaluation summary; {fix}")
    try:
        table = pq.read_table(path / "episodes.parquet")
        finals = final_scores(table)
    except (pa.ArrowException, pl.exceptions.PolarsError, OSError, KeyError, ValueError) as exc:
        raise ArgumentError(f"{path / 'episodes.parquet'} is not an episodes table ({type(exc).__name__}: "
                            f"{str(exc).splitlines()[0][:120] if str(exc) else 'empty'}); {fix}") from exc
    if not finals:
        raise ArgumentError(f"{path / 'episodes.parquet'} holds no episodes; {fix}")
    summary["start_scores"] = final_scores(table, step=0)[next(iter(finals))]  # the start view: the same for every policy
    if name:
        if policy not in finals:
            raise ArgumentError(f"{path}: no policy {policy!r} in its episodes; it flew {sorted(finals)}")
        finals = {name: finals[policy]}
    return finals, summary, str(path)


def merge(sources: list[str]) -> tuple[dict[str, np.ndarray], dict]:
    finals: dict[str, np.ndarray] = {}
    first: dict | None = None
    origin: dict[str, str] = {}
    for text in sources:
        mine, summary, folder = read_source(text)
        if first is None:
            first = summary
        different = [k for k in SAME if summary.get(k) != first.get(k)]
        if different:
            k = different[0]
            raise ArgumentError(f"{folder} flew other episodes than {sources[0]}: {k} {summary.get(k)!r} != {first.get(k)!r}; "
                                "evaluate both with the same --data, --seed, --start, --steps and --episodes")
        if not np.allclose(summary["start_scores"], first["start_scores"], atol=1e-9):
            raise ArgumentError(f"{folder} and {sources[0]} start their episodes from other views (another build of the "
                                "simulator or another version); evaluate both with the same code and data")
        for name, values in mine.items():
            if name in finals:
                if not np.allclose(finals[name], values, atol=1e-9):
                    raise ArgumentError(f"policy {name!r} scores differently in {folder} and {origin[name]}: not the same episodes "
                                        "(or another build of the simulator); name one of them NAME=DIR:POLICY")
                continue
            finals[name], origin[name] = values, folder
    return finals, {k: first.get(k) for k in SAME} | {"sources": origin}


def pool_seeds(finals: dict[str, np.ndarray], groups: list[str]) -> dict[str, list[str]]:
    """Add each `NAME=A,B,C` group's per-episode mean to `finals`; {NAME: [A, B, C]}."""
    pooled = {}
    for text in groups:
        name, _, members = text.partition("=")
        members = [m.strip() for m in members.split(",") if m.strip()]
        unknown = [m for m in members if m not in finals]
        if not name or len(members) < 2 or unknown:
            raise ArgumentError(f"--seeds {text!r}: write NAME=A,B[,C...] of at least two compared policies"
                                + (f"; unknown {unknown} (known: {sorted(finals)})" if unknown else ""))
        finals[name] = np.mean([finals[m] for m in members], axis=0)
        pooled[name] = members
    return pooled


def results_markdown(finals: dict[str, np.ndarray], pooled: dict[str, list[str]], paired: dict, meta: dict) -> str:
    lines = [f"# Paired comparison: {meta['dataset']}, {meta['episodes']} episodes x {meta['steps']} steps, start {meta['start']}", "",
             "Final score = exp(-d) to the nearest gallery embedding, 0 when the face is lost (unfiltered).", "",
             "| policy | final score (%) | episodes |", "|---|---|---|"]
    lines += [f"| {name} | {100 * v.mean():.2f} ± {100 * v.std():.2f} | {len(v)} |" for name, v in finals.items()]
    lines += ["", "## Paired differences", ""] + paired_markdown(paired, "episodes")
    for name, members in pooled.items():
        means = np.array([finals[m].mean() for m in members])
        lines += ["", f"## {name}: {len(members)} seeds", "",
                  f"Final score across seeds: {100 * means.mean():.2f} ± {100 * means.std(ddof=1):.2f} % (mean ± sd; each seed: "
                  + ", ".join(f"{m} {100 * v:.2f}" for m, v in zip(members, means)) + f"). `{name}` above is the per-episode "
                  "mean of the seeds' final scores."]
    return "\n".join(lines) + "\n"


def compare(sources: list[str], seeds: list[str], bootstrap_seed: int = 0) -> tuple[dict, str]:
    """(summary.json's dict, results.md's text) of the sources' final scores, seed groups pooled, paired by bootstrap."""
    finals, meta = merge(sources)
    pooled = pool_seeds(finals, seeds)
    paired = paired_rows(finals, seed=bootstrap_seed)
    summary = {**meta, "bootstrap_seed": bootstrap_seed, "final_score": {n: float(v.mean()) for n, v in finals.items()},
               "seeds": {n: {"members": m, "mean": float(np.mean([finals[x].mean() for x in m])),
                             "sd": float(np.std([finals[x].mean() for x in m], ddof=1))} for n, m in pooled.items()},
               "paired": paired}
    return summary, results_markdown(finals, pooled, paired, meta)
