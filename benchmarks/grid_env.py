"""ActiveFaceGrid-v0's step rate: walks batched over a version's recorded grids, crops included, beside the live env's.

    python -m benchmarks.grid_env --data /data/policy/latest          # writes benchmarks/results/grid_env.json

GridVectorEnv with `--walks` walks (256: the bar's batch) and random Discrete(9) actions, `--rounds` rounds of
`--seconds` each; env steps/s = walks x step() calls / seconds, resets at each walk's end included. Every step
gathers each walk's face and depth crops from the memory-mapped crop cache, the features, the `avoid` mask and
the info. The same with one walk (ActiveFaceGridEnv, one step() call per env step), and a trial net's decisions
(one batched forward per step) when --checkpoint is given. The live env's rate is benchmarks/env.py's.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

from benchmarks.results import RESULTS, write_result


def get_args_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", default="data/smoke/latest")
    parser.add_argument("--split", default="train")
    parser.add_argument("--walks", type=int, default=256)
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--checkpoint", default=None, help="a trial.pt to time its batched decisions too")
    parser.add_argument("--out", type=Path, default=RESULTS / "grid_env.json")
    return parser


def rate(step, walks: int, seconds: float) -> float:
    calls, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        step()
        calls += 1
    return walks * calls / (time.perf_counter() - start)


def main(argv: list[str] | None = None) -> int:
    args = get_args_parser().parse_args(argv)
    from training.rl.grid_env import ActiveFaceGridEnv, GridVectorEnv

    envs = GridVectorEnv(args.data, args.walks, split=args.split, start="interior")
    one = ActiveFaceGridEnv(args.data, split=args.split, start="interior")
    rng = np.random.default_rng(0)
    envs.reset(seed=0)
    one.reset(seed=0)
    envs.step(rng.integers(0, 9, args.walks))  # the crop cache's pages in
    state = {"left": 10}

    def single():
        if state["left"] == 0:
            one.reset()
            state["left"] = 10
        one.step(int(rng.integers(0, 9)))
        state["left"] -= 1

    batched = [rate(lambda: envs.step(rng.integers(0, 9, args.walks)), args.walks, args.seconds) for _ in range(args.rounds)]
    singles = [rate(single, 1, args.seconds) for _ in range(args.rounds)]
    result = {"data": str(args.data), "split": args.split, "walks": args.walks, "rounds": args.rounds, "seconds_per_round": args.seconds,
              "crop_size": list(envs.walks.world.size), "cached_crops": int(len(envs.walks.world.cache)),
              "batched_steps_per_second": [round(r) for r in batched], "batched_median": round(float(np.median(batched))),
              "single_env_steps_per_second": [round(r) for r in singles], "single_median": round(float(np.median(singles))),
              "bar_steps_per_second": 20000, "machine": {"cpus": os.cpu_count(), "torch_threads": None}}
    if args.checkpoint:
        import torch

        from training.rl.fly import grid_policy

        torch.set_num_threads(2)
        actor = grid_policy(f"trial:{args.checkpoint}")
        obs, info = envs.reset(seed=1)
        box = {"obs": obs, "info": info}

        def decided():
            box["obs"], _, _, _, box["info"] = envs.step(actor(box["obs"], box["info"], envs))

        with_net = [rate(decided, args.walks, args.seconds) for _ in range(args.rounds)]
        result |= {"checkpoint": args.checkpoint, "with_trial_net_steps_per_second": [round(r) for r in with_net],
                   "with_trial_net_median": round(float(np.median(with_net)))}
        result["machine"]["torch_threads"] = torch.get_num_threads()
    result["bar_met"] = result["batched_median"] >= 20000
    write_result(result, args.out)
    print(json.dumps({k: result[k] for k in ("batched_median", "single_median", "bar_met")}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
