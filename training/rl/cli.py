"""`activeface-rl`: reinforcement learning on a version's recorded grids, three ways.

    activeface-rl memory   --data /data/policy/latest --checkpoint runs/policy/trial.pt --out runs/rl/memory     # the best
    activeface-rl finetune --data /data/policy/latest --checkpoint runs/policy/trial.pt --out runs/rl/finetune
    activeface-rl ppo      --data /data/policy/latest --out runs/rl/ppo --timesteps 1000000    # pip install '.[rl]'
    activeface-eval --checkpoint runs/rl/memory/memory.pt --episodes 300 --policies model,stay,oracle,parallax

memory    the imitation net plus a GRU over the flight's own views and moves, trained by policy gradient on sampled
          walks (training/rl/memory.py); writes memory.pt, memory.json, curve.csv, curve.png
finetune  the imitation net's head trained for the exact expected final score of its walks (training/rl/finetune.py);
          writes trial.pt, finetune.json, curve.csv, curve.png; resumes from finetune-state.pt
ppo       Stable-Baselines3 PPO from scratch on ActiveFaceGrid-v0 walks, the trial net's CNN as the feature extractor
          (training/rl/ppo.py); writes agent.zip, ppo.json, curve.csv, curve.png

Each trains on the train grids, selects on held-out train scenes (never the val grids), then replays its choice on
the val grids against stay, parallax, the grid oracle, the exact optimum and a perfect follower of the exact plan.
"""

from __future__ import annotations

import argparse
import sys

from core.cli import ArgumentParser, run
from core.settings import add_options, from_namespace
from training.rl.settings import FinetuneSettings, MemorySettings, PPOGridSettings

COMMANDS = {"memory": (MemorySettings, "training.rl.memory", "run_memory"),
            "finetune": (FinetuneSettings, "training.rl.finetune", "run_finetune"),
            "ppo": (PPOGridSettings, "training.rl.ppo", "run_ppo")}


def get_args_parser() -> argparse.ArgumentParser:
    p = ArgumentParser(prog="activeface-rl", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True, parser_class=ArgumentParser)
    for name, (cls, _, _) in COMMANDS.items():
        add_options(sub.add_parser(name, help=(cls.__doc__ or "").strip().splitlines()[0] if cls.__doc__ else None), cls)
    return p


def execute(args: argparse.Namespace) -> int:
    import importlib

    from schemas.info import check_output

    cls, module, runner = COMMANDS[args.command]
    namespace = argparse.Namespace(**{k: v for k, v in vars(args).items() if k != "command"})
    settings = from_namespace(cls, namespace)
    check_output(settings.out, "--out")
    record = getattr(importlib.import_module(module), runner)(settings)
    print(f"{args.command}: {settings.out} in {record['seconds']} s")
    return 0


def main(argv: list[str] | None = None) -> int:
    return run(lambda argv: execute(get_args_parser().parse_args(argv)), argv)


if __name__ == "__main__":
    sys.exit(main())
