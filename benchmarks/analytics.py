"""Table analytics, polars against the numpy code it replaced, side by side in one run.

    python -m benchmarks.analytics --data /tmp/policy-data/policy/latest   # writes benchmarks/results/analytics.json

The code before issue 14 is loaded from git (commit 186d95f) and run on the same inputs:
1. closed-loop summaries (`training.live.report.summarise`) of a 500-episode x 11-step
   x 5-policy table (steps 0..10), synthetic, with faces lost;
2. the realism report (`pipelines.quality.realism_report`) of the version's score tables;
3. the label class balance (`labelers.store.class_balance`) of each label column;
4. the replay summary (`training.offline.report.summarise`), numpy today, against a polars
   candidate written here: it stays numpy if polars loses;
5. the label engine's smoothing (`labelers.rules.smooth`, 300,000 cells) against a polars
   rolling mean: the engine moves to polars only if that is faster *and* bit-exact.
Each number pair must agree (max |difference| reported); times are the median of 31 interleaved runs.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import time
import types
from pathlib import Path

import numpy as np
import polars as pl
import pyarrow as pa

from benchmarks.results import RESULTS, write_result

REPO = Path(__file__).resolve().parent.parent
BEFORE = "186d95f"


def module_at(rev: str, path: str) -> types.ModuleType:
    """A module's source as it was at `rev`, loaded beside today's (its imports resolve in today's tree)."""
    source = subprocess.run(["git", "-C", str(REPO), "show", f"{rev}:{path}"], capture_output=True, text=True, check=True).stdout
    module = types.ModuleType(f"before_{path.replace('/', '_')[:-3]}")
    exec(compile(source, f"{rev}:{path}", "exec"), module.__dict__)
    return module


def seconds(before, after, *args, repeats: int = 31) -> tuple[float, float]:
    """Median wall time of each, the two calls interleaved (so that drift of the box hits both alike)."""
    before(*args), after(*args)
    times: tuple[list, list] = ([], [])
    for _ in range(repeats):
        for fn, out in ((before, times[0]), (after, times[1])):
            start = time.perf_counter()
            fn(*args)
            out.append(time.perf_counter() - start)
    return statistics.median(times[0]), statistics.median(times[1])


def max_difference(a, b, path: str = "") -> float:
    """Largest |a - b| over the numbers of two nested results; anything else must be equal."""
    if isinstance(a, dict):
        assert list(a) == list(b) or set(a) == set(b), f"{path}: keys differ"
        return max([max_difference(a[k], b[k], f"{path}.{k}") for k in a] or [0.0])
    if isinstance(a, (list, tuple)):
        assert len(a) == len(b), f"{path}: lengths differ"
        return max([max_difference(x, y, path) for x, y in zip(a, b)] or [0.0])
    if a is None or b is None:
        assert a is None and b is None, f"{path}: {a!r} vs {b!r}"
        return 0.0
    if isinstance(a, float) or isinstance(b, float):
        return abs(float(a) - float(b))
    assert a == b, f"{path}: {a!r} vs {b!r}"
    return 0.0


def compare(name: str, before, after, *args) -> dict:
    diff = max_difference(before(*args), after(*args))
    t_before, t_after = seconds(before, after, *args)
    row = {"max_abs_difference": diff, "numpy_s": round(t_before, 5), "polars_s": round(t_after, 5),
           "speedup": round(t_before / t_after, 2)}
    print(f"{name:28s} numpy {t_before * 1000:8.2f} ms  polars {t_after * 1000:8.2f} ms  x{row['speedup']:<5}  max |diff| {diff:.2e}")
    return row


def episodes_table(episodes: int = 500, steps: int = 10, seed: int = 0) -> pa.Table:
    rng = np.random.default_rng(seed)
    policies = ["model", "stay", "random", "oracle", "parallax"]
    n = episodes * len(policies) * (steps + 1)
    lost = rng.random(n) < 0.05
    return pa.table({
        "episode": pa.array(np.repeat(np.arange(episodes), len(policies) * (steps + 1)), pa.int32()),
        "policy": np.tile(np.repeat(policies, steps + 1), episodes),
        "step": pa.array(np.tile(np.arange(steps + 1), episodes * len(policies)), pa.int16()),
        "score": np.where(lost, 0.0, rng.uniform(0.3, 1.0, n)), "true_score": np.where(lost, 0.0, rng.uniform(0.3, 1.0, n)),
        "correct": rng.random(n) < 0.8, "face_lost": lost,
        "start_redraws": pa.array(np.repeat(rng.integers(0, 3, episodes), len(policies) * (steps + 1)), pa.int16()),
    })


def replay_polars(results: dict, start_detected: dict) -> dict:
    """The replay summary with polars (the candidate): one frame per start set and policy, grouped by start group."""
    from training.offline.report import add_gains

    summary = {}
    for which, by_policy in results.items():
        summary[which] = {}
        for group in ("all", "detected", "undetected"):
            stats = {}
            for name, walked in by_policy.items():
                score = walked["score"]
                frame = pl.DataFrame({"detected_start": start_detected[which], "final_detected": walked["detected"][:, -1],
                                      "final_correct": walked["correct"][:, -1], **{f"s{i}": score[:, i] for i in range(score.shape[1])}})
                keep = {"all": pl.lit(True), "detected": pl.col("detected_start"), "undetected": ~pl.col("detected_start")}[group]
                last = f"s{score.shape[1] - 1}"
                row = frame.filter(keep).select(walks=pl.len(), start_score=pl.col("s0").mean(), final_score=pl.col(last).mean(),
                                                final_score_std=pl.col(last).std(ddof=0),
                                                steps=pl.concat_list([pl.col(f"s{i}").mean() for i in range(score.shape[1])]),
                                                final_face_lost=1 - pl.col("final_detected").mean(),
                                                final_rank1=pl.col("final_correct").mean()).row(0, named=True)
                if not row["walks"]:
                    stats[name] = {"walks": 0}
                    continue
                steps = row.pop("steps")
                stats[name] = {"walks": row["walks"], "start_score": row["start_score"], "final_score": row["final_score"],
                               "final_score_std": row["final_score_std"], "score_per_step": [round(float(v), 6) for v in steps],
                               "final_face_lost": row["final_face_lost"], "final_rank1": row["final_rank1"]}
            summary[which][group] = add_gains(stats)
    return summary


def smooth_polars(series: np.ndarray, width: int) -> np.ndarray:
    """labelers.rules.smooth with polars (the candidate): a centred rolling mean per row over the available values."""
    rows, n = series.shape
    frame = pl.DataFrame({"row": np.repeat(np.arange(rows), n), "value": series.ravel()}).with_columns(pl.col("value").fill_nan(None))
    out = frame.select(pl.col("value").rolling_mean(window_size=width, center=True, min_samples=1).over("row"))["value"]
    return out.fill_null(np.nan).to_numpy().reshape(rows, n)


def get_args_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, default=Path("/tmp/policy-data/policy/latest"), help="a labelled version")
    parser.add_argument("--out", type=Path, default=RESULTS / "analytics.json")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = get_args_parser()
    args = parser.parse_args(argv)
    from labelers import store
    from pipelines import quality
    from schemas.info import open_version
    from schemas.tables import SCENES, SCORES, read_table
    from training.live import report as eval_report
    from training.offline import report as replay_report
    from training.offline import walks

    version = open_version(args.data)
    scores = pa.concat_tables([read_table(p, SCORES) for p in version.scores_files()])
    scenes = read_table(version.file("scenes.parquet"), SCENES)
    split_of = dict(zip(scenes.column("scene_id").to_pylist(), scenes.column("split").to_pylist()))
    labels, _ = store.read_labels(version)
    result = {"data": str(args.data), "before_commit": BEFORE, "score_rows": scores.num_rows}
    episodes = episodes_table()
    result["episodes_summary"] = {"rows": episodes.num_rows,
                                  **compare("episodes summary", module_at(BEFORE, "training/live/report.py").summarise,
                                            eval_report.summarise, episodes)}
    result["realism_report"] = compare("realism report", module_at(BEFORE, "pipelines/quality.py").realism_report,
                                       quality.realism_report, scores, scenes)
    old_store = module_at(BEFORE, "labelers/store.py")
    result["class_balance"] = {name: compare(f"class balance {name}", old_store.class_balance, store.class_balance, labels, name, split_of)
                               for name in version.info.labels}
    grids = walks.load_grids(version, "val")
    start_cells = {w: walks.starts(grids, w) for w in walks.START_SETS}
    policies = {"stay": walks.StayReplay(), "random": walks.RandomReplay(), "grid-oracle": walks.GridOracle()}
    results = {w: {n: walks.walk(grids, c, p, 10) for n, p in policies.items()} for w, c in start_cells.items()}
    detected = {w: grids.detected[c[:, 0], c[:, 1], c[:, 2]] for w, c in start_cells.items()}
    result["replay_summary"] = {"walks": int(sum(len(c) for c in start_cells.values())),
                                **compare("replay summary", replay_report.summarise, replay_polars, results, detected)}
    kept = "numpy" if result["replay_summary"]["speedup"] >= 1 else "polars"
    result["replay_summary"]["kept"] = kept
    result["replay_summary"]["note"] = ("the walks are already (walks x steps) numpy arrays: numpy's column means need no frame; "
                                        f"the {kept} code is what training.offline.report runs")
    from benchmarks.labels import synthetic_grids
    from labelers.rules import smooth

    series = synthetic_grids(750, 20).reshape(-1, 20)
    numpy_out, polars_out = smooth(series, 3), smooth_polars(series, 3)
    t_numpy, t_polars = seconds(smooth, smooth_polars, series, 3)
    known = ~np.isnan(numpy_out)
    exact = bool(np.array_equal(np.isnan(numpy_out), np.isnan(polars_out)) and np.array_equal(numpy_out[known], polars_out[known]))
    result["label_smoothing"] = {"cells": int(series.size), "numpy_s": round(t_numpy, 5), "polars_s": round(t_polars, 5),
                                 "speedup": round(t_numpy / t_polars, 2), "bit_exact": exact,
                                 "max_abs_difference": float(np.nanmax(np.abs(numpy_out - polars_out))),
                                 "kept": "polars" if exact and t_polars < t_numpy else "numpy"}
    print(f"{'label smoothing':28s} numpy {t_numpy * 1000:8.2f} ms  polars {t_polars * 1000:8.2f} ms  "
          f"x{result['label_smoothing']['speedup']:<5}  bit-exact {exact}")
    write_result(result, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
