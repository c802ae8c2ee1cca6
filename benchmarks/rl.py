"""Issue 43's replay table: the RL actors against the imitation net they start from, paired over the same val walks.

    python -m benchmarks.rl --data /data/policy/latest --imitation s0=runs/policy/trial.pt ... --memory s0=runs/rl-s0/memory.pt ...

Every policy walks every detected interior start, every detected centre start and every interior start, face or not
(replay's `--start any`), of the val grids; seeds of one
method are pooled per walk (the mean of their final scores), and paired differences are bootstrapped over scenes,
as replay's are. Writes benchmarks/results/rl.json.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from benchmarks.results import RESULTS, write_result


def get_args_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", required=True)
    for method in ("imitation", "memory", "finetune", "ppo"):
        p.add_argument(f"--{method}", nargs="*", default=[], metavar="SEED=PATH")
    p.add_argument("--out", type=Path, default=RESULTS / "rl.json")
    return p


def main(argv=None) -> int:
    import torch

    from core.stats import paired_difference
    from schemas.info import open_version
    from training.offline.walks import walk
    from training.rl.actor import load_memory
    from training.rl.fly import ActorReplay
    from training.rl.memory import MemoryReplay
    from training.rl.ppo import GridAgent
    from training.trial.fit import SplitData, policy_on
    from training.trial.net import load_trial
    from training.trial.replay import GROUPS, REPLAY_BORDER, ReplayBench
    from training.trial.settings import TrialSettings

    args = get_args_parser().parse_args(argv)
    torch.set_num_threads(2)
    version = open_version(args.data)
    policies: dict[str, dict[str, object]] = {}
    val = None
    for method in ("imitation", "finetune", "memory", "ppo"):
        for item in getattr(args, method):
            seed, _, path = item.partition("=")
            if method == "ppo":
                policy = ActorReplay(args.data, "val", GridAgent(path))
            elif method == "memory":
                net, inputs, memory, state = load_memory(path)
                val = val or SplitData(version, "val", net.args, 10, 2, False, REPLAY_BORDER)
                policy = MemoryReplay(net, inputs, memory, val, 10, float(state.get("last_margin", 0.0)))
            else:
                net, inputs, state = load_trial(path)
                val = val or SplitData(version, "val", net.args, 10, 2, False, REPLAY_BORDER)
                policy = policy_on(net, inputs, val, TrialSettings(data=args.data, out="-", args=net.args), float(state.get("last_margin", 0.0)))
            policies.setdefault(method, {})[seed] = policy
    bench = ReplayBench(val, 10)
    result = {"data": str(args.data), "dataset": version.info.version, "groups": {}}
    for which, group in GROUPS:  # replay's: detected interior and centre starts, and every interior start (`--start any`)
        cells = bench.cells[which] if group == "all" else bench.cells[which][bench.detected[which]]
        scenes = val.grids.scene_ids[cells[:, 0]]
        start = val.grids.score[tuple(cells.T)]
        finals = {name: walk(val.grids, cells, p, 10)["score"][:, -1] for name, p in bench.policies.items()}
        seeds = {}
        for method, by_seed in policies.items():
            runs = {seed: walk(val.grids, cells, p, 10)["score"][:, -1] for seed, p in by_seed.items()}
            seeds[method] = {seed: round(100 * float(f.mean() - start.mean()), 2) for seed, f in runs.items()}
            finals[method] = np.mean(list(runs.values()), axis=0)
        gains = {name: round(100 * float(f.mean() - start.mean()), 2) for name, f in finals.items()}
        paired = {}
        for name in finals:
            for ref in ("imitation", "parallax", "grid-oracle", "follower"):
                if ref in finals and ref != name and name not in ("stay",):
                    d = paired_difference(finals[name], finals[ref], scenes)
                    paired.setdefault(name, {})[ref] = {k: round(100 * d[k], 2) for k in ("mean", "low", "high")}
        result["groups"][f"{which}_{group}"] = {"walks": int(len(cells)), "gain_over_stay": gains, "seeds": seeds, "paired": paired}
    write_result(result, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
