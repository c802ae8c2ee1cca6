"""What a second view costs: one-view and two-view runs of the CPU recipe's model side by side.

    python -m benchmarks.views --data /tmp/policy-data/policy/latest      # a labelled version
    python -m benchmarks.views                                             # a fresh smoke version

Measured in one run, alternating the two so that load on the machine hits both alike:
the input pipeline (read, decode, augment, batch: samples/s at 80x64, 1 worker; a two-view
sample decodes a second crop), the train step (forward, backward, Adam; MobileNetV3-Small,
no depth head, batch 64) and one live decision (decode the crops and run the model, batch 1).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from benchmarks.results import RESULTS, write_result
from benchmarks.train import pipeline_rate, smoke_version
from schemas.info import DatasetError, open_version
from training.fit.data import DataSpec, label_index, split_shards
from training.net.model import TWO_VIEW_CHANNELS, HydraNet, ModelArgs, hydra_loss
from training.policies.crop import ModelPolicy
from training.policies.moves import Context

SIZE = (80, 64)


def train_rate(views: int, steps: int, batch_size: int = 64) -> float:
    torch.manual_seed(0)
    model = HydraNet(ModelArgs(backbone="mobilenet_v3_small", depth=False, views=views)).train()
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-3)
    channels = 3 if views == 1 else TWO_VIEW_CHANNELS
    batch = {"image": torch.randn(batch_size, channels, *SIZE), "h": torch.softmax(torch.randn(batch_size, 3), 1),
             "v": torch.softmax(torch.randn(batch_size, 3), 1)}
    for step in range(steps + 2):
        if step == 2:  # the first steps allocate: not timed
            start = time.perf_counter()
        losses = hydra_loss(model(batch["image"]), batch)
        optimizer.zero_grad()
        losses["total"].backward()
        optimizer.step()
    return steps * batch_size / (time.perf_counter() - start)


def decide_seconds(views: int, crops: tuple[bytes, bytes], repeats: int) -> float:
    model = HydraNet(ModelArgs(backbone="mobilenet_v3_small", depth=False, views=views)).eval()
    policy = ModelPolicy.wrap(model, SIZE, 0.0, "cpu")
    rng = np.random.default_rng(0)
    context = Context(crops, (1, 0), rng, look=None, previous=crops if views == 2 else None)
    policy.decide(context)
    start = time.perf_counter()
    for _ in range(repeats):
        policy.decide(context)
    return (time.perf_counter() - start) / repeats


def get_args_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", default="data/default/latest")
    parser.add_argument("--labels", default="ec")
    parser.add_argument("--samples", type=int, default=3000, help="timed samples per pipeline measurement (default: %(default)s)")
    parser.add_argument("--steps", type=int, default=6, help="timed train steps per measurement (default: %(default)s)")
    parser.add_argument("--rounds", type=int, default=3, help="alternating rounds; the best of each is kept (default: %(default)s)")
    parser.add_argument("--out", type=Path, default=RESULTS / "views.json")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = get_args_parser()
    args = parser.parse_args(argv)
    if "OMP_NUM_THREADS" not in os.environ:
        torch.set_num_threads(max(1, min(4, os.cpu_count() or 1)))
    with tempfile.TemporaryDirectory() as tmp:
        try:
            version = open_version(args.data)
            index = label_index(version, args.labels)
        except (DatasetError, ValueError):
            print(f"{args.data} has no {args.labels!r} labels: using a fresh smoke version")
            version = smoke_version(Path(tmp))
            index = label_index(version, args.labels)
        shards = split_shards(DataSpec(version, index, "train", 64))
        crops = shards.read(index.keys("train")[0])
        best: dict[str, dict[int, float]] = {"pipeline": {}, "train": {}, "decide": {}}
        for _ in range(args.rounds):
            for views in (1, 2):
                spec = DataSpec(version, index, "train", 64, seed=0, augment=True, shuffle=True, input_size=SIZE, views=views)
                measured = {"pipeline": pipeline_rate(spec, 1, args.samples), "train": train_rate(views, args.steps),
                            "decide": -decide_seconds(views, crops, 50)}  # negated: the best is the largest
                for what, value in measured.items():
                    best[what][views] = max(best[what].get(views, -float("inf")), value)
                print(views, measured, flush=True)
    result = {"benchmark": "views", "data": version.info.version, "input": list(SIZE), "backbone": "mobilenet_v3_small",
              "threads": torch.get_num_threads(), "rounds": args.rounds}
    for views in (1, 2):
        result[f"pipeline_samples_per_second_{views}view"] = round(best["pipeline"][views], 1)
        result[f"train_samples_per_second_{views}view"] = round(best["train"][views], 1)
        result[f"decide_ms_{views}view"] = round(-1000 * best["decide"][views], 2)
    result["pipeline_slowdown"] = round(best["pipeline"][1] / best["pipeline"][2], 2)
    result["train_slowdown"] = round(best["train"][1] / best["train"][2], 2)
    result["decide_slowdown"] = round(best["decide"][1] / best["decide"][2], 2)
    write_result(result, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
