"""Everything a training run is told, as one typed value: the defaults of `activeface-train` live here.

    from training.fit.settings import TrainSettings
    settings = TrainSettings(labels="ec", data="data/smoke/latest", max_steps=20)
    fit(settings)                                   # training.fit.trainer

`activeface-train` makes its flags from these fields (name, type, default, help, choices:
core.settings), and the recipe and the experiment matrix build settings directly, so no caller
restates a default or writes a command line. The defaults are the thesis configuration (docs/method.md §4-5).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from core.settings import option
from training.net.backbones import BACKBONES, INPUT_SIZE


@dataclass
class TrainSettings:
    labels: str = option(help="label column of labels.parquet (ds, ir, ss, ec, plan or a variant)")
    data: str = option("data/default/latest", "dataset version folder")
    backbone: str = option("efficientnet_b0", "torchvision backbone", choices=tuple(sorted(BACKBONES)))
    no_depth: bool = option(False, "drop the depth head (and its loss)")
    views: int = option(1, "1: the current crop; 2: also the previous crop and move as a second input (parallax; trained from "
                        "recorded neighbours; training.net.model.two_view_input)", choices=(1, 2))
    pretrained: bool = option(False, "start from torchvision's ImageNet weights (needs them cached or network)")
    epochs: int = option(100, "maximum epochs")
    max_steps: int | None = option(None, "stop after this many optimiser steps in total", show_default=False)
    batch_size: int = option(32)
    input_size: list[int] = option(list(INPUT_SIZE), "network input height and width; crops are resized to it (the thesis's)",
                                   nargs=2, metavar=("H", "W"))
    workers: int = option(0, "DataLoader worker processes decoding and augmenting")
    lr: float = option(5e-5, "Adam learning rate")
    schedule: str = option("plateau", "plateau: halve the lr when val loss stalls (thesis); cosine: warm-up then cosine to 0 over "
                           "the budget", choices=("plateau", "cosine"))
    patience: int = option(5, "early stopping: epochs without a better selection score")
    select: str = option("replay", "best.pt: the epoch with the best replay gain on the val grids, or the lowest val loss; both "
                         "are recorded", choices=("replay", "loss"))
    replay_steps: int = option(10, "walk length of the selection replay")
    depth_weight: float = option(0.8, "weight of the depth MSE")
    max_score: float | None = option(None, "drop training samples whose score is above this (ref used 0.85 on another score "
                                     "scale; default: keep all, the drop count is printed)", show_default=False)
    seed: int = option(0, "data order, augmentation and initialisation seed")
    device: str = option("auto", "auto (CUDA when present), cpu, cuda, cuda:N")
    out: str = option("runs", "runs root")
    name: str | None = option(None, "run folder name (default: <labels>-<backbone>-<depth|nodepth>)", show_default=False)
    resume: bool = option(False, "continue runs/<name>/last.pt exactly (same batches, same lr)")
    no_progress: bool = option(False, "no progress bars")

    def run_config(self) -> dict:
        """What a run records of its settings (checkpoints, config.json): every field but `resume`."""
        return {k: v for k, v in dataclasses.asdict(self).items() if k != "resume"}

