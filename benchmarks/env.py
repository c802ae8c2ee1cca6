"""Step cost of ActiveFaceEnv beside the live evaluator's, one process (one core), same version.

    python -m benchmarks.env --data data/smoke/latest          # writes benchmarks/results/env.json

The env: random actions over episodes of `--steps` moves; steps/s counts step() calls only,
resets (a scene staged, redrawn until the start shows a face) are timed apart. The evaluator:
`EpisodeWorker.run` on the same kind of episodes with the `random` policy (one policy, so every
step renders a new view as an env step does), per step.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from benchmarks.results import RESULTS, write_result


def get_args_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", default="data/smoke/latest")
    parser.add_argument("--episodes", type=int, default=8)
    parser.add_argument("--steps", type=int, default=10)
    parser.add_argument("--out", type=Path, default=RESULTS / "env.json")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = get_args_parser()
    args = parser.parse_args(argv)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import torch

    from training.env import ActiveFaceEnv
    from training.live.episodes import EpisodePlan, EpisodeWorker, episode_seed

    torch.set_num_threads(1)
    env = ActiveFaceEnv(args.data, steps=args.steps)
    rng = np.random.default_rng(0)
    step_s = reset_s = 0.0
    for episode in range(args.episodes):
        start = time.perf_counter()
        env.reset(seed=episode)
        reset_s += time.perf_counter() - start
        start = time.perf_counter()
        for _ in range(args.steps):
            env.step(int(rng.integers(9)))
        step_s += time.perf_counter() - start
    setup = env.setup.__class__(**{**env.setup.__dict__, "policies": ("random",), "projected_crops": False})
    env.close()
    worker = EpisodeWorker(setup)
    start = time.perf_counter()
    for episode in range(args.episodes):
        worker.run(EpisodePlan(episode, episode_seed(0, episode)))
    eval_s = time.perf_counter() - start
    worker.close()
    steps = args.episodes * args.steps
    result = {"data": str(args.data), "episodes": args.episodes, "steps_per_episode": args.steps,
              "env_steps_per_s": round(steps / step_s, 2), "env_ms_per_step": round(1000 * step_s / steps, 1),
              "env_reset_s": round(reset_s / args.episodes, 3),
              "evaluator_ms_per_step_including_resets": round(1000 * eval_s / steps, 1),
              "env_ms_per_step_including_resets": round(1000 * (step_s + reset_s) / steps, 1)}
    print(f"env: {result['env_steps_per_s']} steps/s ({result['env_ms_per_step']} ms), reset {result['env_reset_s']} s; "
          f"with resets {result['env_ms_per_step_including_resets']} ms/step vs the evaluator's "
          f"{result['evaluator_ms_per_step_including_resets']} ms/step")
    write_result(result, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
