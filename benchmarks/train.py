"""Trainer benchmark: input pipeline samples/s by worker count, and train-step samples/s by backbone and size.

    python -m benchmarks.train --data /tmp/policy-data/policy/latest     # a labelled version ('ec'), else a fresh smoke one
    python -m benchmarks.train --quick                                    # fewer samples and backbones

Pipeline: read by key from the shards, decode, resize, augment (colour, blur, perspective),
batch and normalise, at 160x128 (the thesis size, goal >= 1,500 samples/s on 2 cores) and
at the CPU recipe's 80x64, with 0, 1 and 2 DataLoader workers. Train step: forward,
backward and Adam step of a HydraNet without the depth head (and the recipe's with it),
batch 64, on this machine's threads; that is what an epoch costs.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import torch

from benchmarks.results import RESULTS, write_result
from schemas.info import DatasetError, open_version
from training.fit.data import DataSpec, batches, label_index, split_shards
from training.net.model import HydraNet, ModelArgs, hydra_loss

REPO = Path(__file__).resolve().parent.parent
BACKBONES = ("mobilenet_v3_small", "resnet18", "efficientnet_b0", "mobilenet_v3_large")
SIZES = ((160, 128), (80, 64))


def smoke_version(root: Path):
    from labelers.cli import main as labels
    from pipelines.cli import main as sweep

    assert sweep(["--config", str(REPO / "configs" / "smoke.toml"), "--out", str(root), "--no-progress"]) == 0
    assert labels(["--data", str(root / "smoke" / "latest"), "--method", "ec", "--no-figures"]) == 0
    return open_version(root / "smoke" / "latest")


def pipeline_rate(spec: DataSpec, workers: int, samples: int) -> float:
    """Samples/s of whole batches, after the first batch (worker start-up not timed)."""
    stream = batches(spec, epoch=0, workers=workers)
    next(stream)
    count, start = 0, time.perf_counter()
    for batch in stream:
        count += len(batch["key"])
        if count >= samples:
            break
    rate = count / (time.perf_counter() - start)
    stream.close()
    return rate


def train_rate(backbone: str, size: tuple[int, int], depth: bool, steps: int, batch_size: int = 64) -> float:
    torch.manual_seed(0)
    model = HydraNet(ModelArgs(backbone=backbone, depth=depth)).train()
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-3)
    batch = {"image": torch.randn(batch_size, 3, *size), "depth": torch.rand(batch_size, 1, *size),
             "h": torch.softmax(torch.randn(batch_size, 3), 1), "v": torch.softmax(torch.randn(batch_size, 3), 1)}
    for step in range(steps + 2):
        if step == 2:  # the first steps allocate: not timed
            start = time.perf_counter()
        losses = hydra_loss(model(batch["image"]), batch)
        optimizer.zero_grad()
        losses["total"].backward()
        optimizer.step()
    return steps * batch_size / (time.perf_counter() - start)


def get_args_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", default="data/default/latest")
    parser.add_argument("--labels", default="ec")
    parser.add_argument("--samples", type=int, default=6000, help="timed samples per pipeline measurement (default: %(default)s)")
    parser.add_argument("--steps", type=int, default=4, help="timed train steps per backbone (default: %(default)s)")
    parser.add_argument("--quick", action="store_true", help="1,500 samples, two backbones")
    parser.add_argument("--out", type=Path, default=RESULTS / "train.json")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = get_args_parser()
    args = parser.parse_args(argv)
    if "OMP_NUM_THREADS" not in os.environ:
        torch.set_num_threads(max(1, min(4, os.cpu_count() or 1)))
    samples = 1500 if args.quick else args.samples
    backbones = BACKBONES[:2] if args.quick else BACKBONES

    with tempfile.TemporaryDirectory() as tmp:
        try:
            version = open_version(args.data)
            index = label_index(version, args.labels)
        except (DatasetError, ValueError):
            print(f"{args.data} has no {args.labels!r} labels: using a fresh smoke version")
            version = smoke_version(Path(tmp))
            index = label_index(version, args.labels)
        pipeline = []
        start = time.perf_counter()
        split_shards(DataSpec(version, index, "train", 64))  # read every tar header once
        index_seconds = time.perf_counter() - start
        for size in SIZES:
            spec = DataSpec(version, index, "train", 64, seed=0, augment=True, shuffle=True, input_size=size)
            for workers in (0, 1, 2):
                rate = pipeline_rate(spec, workers, samples)
                pipeline.append({"input": list(size), "workers": workers, "samples_per_second": round(rate, 1)})
                print(pipeline[-1], flush=True)
        training = []
        for backbone in backbones:
            for size in SIZES:
                training.append({"backbone": backbone, "input": list(size), "depth_head": False,
                                 "samples_per_second": round(train_rate(backbone, size, False, args.steps), 1)})
                print(training[-1], flush=True)
        training.append({"backbone": "mobilenet_v3_small", "input": [80, 64], "depth_head": True,
                         "samples_per_second": round(train_rate("mobilenet_v3_small", (80, 64), True, args.steps), 1)})
        thesis = {"backbone": "efficientnet_b0", "input": [160, 128], "depth_head": True,
                  "samples_per_second": round(train_rate("efficientnet_b0", (160, 128), True, args.steps), 1)}
        training.append(thesis)
        best_160 = max(p["samples_per_second"] for p in pipeline if p["input"] == [160, 128])
        result = {
            "benchmark": "train", "data": version.info.version, "labels": args.labels, "device": "cpu",
            "cpu_count": os.cpu_count(), "threads": torch.get_num_threads(), "batch_size": 64,
            "shard_index_seconds": round(index_seconds, 2), "pipeline": pipeline, "train_step": training,
            "pipeline_goal": ">= 1500 samples/s at 160x128 on 2 cores (decode + augment)",
            "pipeline_goal_met": best_160 >= 1500, "pipeline_best_160x128": best_160,
        }
    write_result(result, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
