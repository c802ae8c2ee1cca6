"""Issue 44's Rerun bar: logging 10 episodes to an .rrd adds <= 10 % to an evaluation without media.

    python -m benchmarks.rerun --data data/default/latest

The same evaluation (10 episodes x 10 steps, stay, oracle and parallax, in this process: --workers 1) runs with and
without `--rerun 10`, alternating, --rounds times each; the ratios of the medians are reported for wall time and for
this process's CPU time (which a busy neighbour does not inflate), with the recording's size and what Rerun's
reader finds in it. Writes benchmarks/results/rerun.json.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import statistics
import tempfile
import time
from pathlib import Path

from benchmarks.results import RESULTS, write_result


def get_args_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", default="data/default/latest", help="dataset version folder")
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--out", type=Path, default=RESULTS / "rerun.json")
    return p


def main(argv=None) -> int:
    from core.recordings import read_entities
    from training.evaluate import main as evaluate

    args = get_args_parser().parse_args(argv)
    seconds: dict[str, list[float]] = {"plain": [], "rerun": []}
    cpu: dict[str, list[float]] = {"plain": [], "rerun": []}
    with tempfile.TemporaryDirectory(prefix="rerun-bench-") as scratch:
        for round_ in range(args.rounds):
            for kind in ("plain", "rerun"):
                out = Path(scratch) / f"{kind}-{round_}"
                extra = ["--rerun", str(args.episodes)] if kind == "rerun" else []
                start, busy = time.perf_counter(), time.process_time()
                with contextlib.redirect_stdout(io.StringIO()):
                    code = evaluate(["--data", args.data, "--policies", "stay,oracle,parallax", "--episodes", str(args.episodes),
                                     "--steps", "10", "--workers", "1", "--out", str(out), "--no-progress", *extra])
                seconds[kind].append(round(time.perf_counter() - start, 2))
                cpu[kind].append(round(time.process_time() - busy, 2))
                if code:
                    raise SystemExit(f"the {kind} evaluation failed ({code})")
        recording = Path(scratch) / "rerun-0" / "episodes.rrd"
        entities = read_entities(recording)
        size = recording.stat().st_size
    plain, rerun = statistics.median(seconds["plain"]), statistics.median(seconds["rerun"])
    episodes = sorted({e.split("/")[1] for e in entities if e.startswith("/episode-")})
    cpu_ratio = statistics.median(cpu["rerun"]) / statistics.median(cpu["plain"])
    result = {"data": args.data, "episodes": args.episodes, "rounds": args.rounds, "seconds": seconds, "cpu_seconds": cpu,
              "plain_median_s": round(plain, 2), "rerun_median_s": round(rerun, 2), "ratio": round(rerun / plain, 3),
              "cpu_ratio": round(cpu_ratio, 3),
              "rrd_bytes": size, "episodes_in_rrd": len(episodes), "entities": len(entities),
              "steps_per_score": sorted({len(v) for e, v in entities.items() if e.endswith("/score")}), "bar_ratio": 1.10}
    write_result(result, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
