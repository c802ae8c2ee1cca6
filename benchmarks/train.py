"""Trainer benchmark: input-pipeline samples/s vs train-step samples/s, same run, default size.

    python -m benchmarks.train                          # data/default/latest (labels 'ec'), else a fresh smoke version
    python -m benchmarks.train --data data/default/latest --steps 8

The pipeline (stream shards, join labels, decode, augment, normalise, batch) must not
be the bottleneck: the ratio pipeline/train should be >= 2 on the CPU. On a GPU the
train step is ~50-100x faster, so there the pipeline needs DataLoader workers.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import torch

from schemas.info import DatasetError, open_version
from training.data import DataSpec, batches, label_index
from training.model import HydraNet, ModelArgs, hydra_loss
from benchmarks.results import RESULTS, write_result

REPO = Path(__file__).resolve().parent.parent


def smoke_version(root: Path):
    from labelers.cli import main as labels
    from pipelines.cli import main as sweep

    assert sweep(["--config", str(REPO / "configs" / "smoke.toml"), "--out", str(root), "--no-progress"]) == 0
    assert labels(["--data", str(root / "smoke" / "latest"), "--method", "ec", "--no-figures"]) == 0
    return open_version(root / "smoke" / "latest")


def cycle(spec: DataSpec):
    epoch = 0
    while True:
        yield from batches(spec, epoch)
        epoch += 1


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", default="data/default/latest")
    parser.add_argument("--labels", default="ec")
    parser.add_argument("--steps", type=int, default=6, help="timed train steps (default: %(default)s)")
    parser.add_argument("--batch-size", type=int, default=32)
    parser.add_argument("--out", type=Path, default=RESULTS / "train.json")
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
        spec = DataSpec(version, index, "train", args.batch_size, seed=0, augment=True, shuffle=True)
        stream = cycle(spec)
        next(stream)  # warm-up: open shards, build transforms
        samples, start = 0, time.perf_counter()
        while samples < args.batch_size * (args.steps + 2):
            samples += len(next(stream)["key"])
        pipeline_rate = samples / (time.perf_counter() - start)

        model = HydraNet(ModelArgs(backbone="efficientnet_b0", depth=True))
        optimizer = torch.optim.Adam(model.parameters(), lr=5e-5)
        batch = next(stream)
        while len(batch["key"]) < args.batch_size:  # a full batch for the timed steps
            batch = next(stream)
        model.train()
        for step in range(args.steps + 1):
            if step == 1:  # the first step allocates: not timed
                start = time.perf_counter()
            losses = hydra_loss(model(batch["image"]), batch)
            optimizer.zero_grad()
            losses["total"].backward()
            optimizer.step()
        train_rate = args.steps * args.batch_size / (time.perf_counter() - start)
        result = {
            "benchmark": "train",
            "data": version.info.version, "labels": args.labels, "device": "cpu", "threads": torch.get_num_threads(),
            "backbone": "efficientnet_b0", "depth_head": True, "batch_size": args.batch_size, "input": [160, 128],
            "pipeline_samples_per_second": round(pipeline_rate, 1),
            "train_samples_per_second": round(train_rate, 1),
            "pipeline_over_train": round(pipeline_rate / train_rate, 2),
            "goal": ">= 2 on CPU",
        }
    write_result(result, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
