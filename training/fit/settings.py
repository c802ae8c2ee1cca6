"""Everything a training run is told, as one typed value: the defaults of `activeface-train` live here.

    from training.fit.settings import TrainSettings
    settings = TrainSettings(labels="ec", data="data/smoke/latest", max_steps=20)
    fit(settings)                                   # training.fit.trainer

`activeface-train` builds its flags from these fields (names, defaults) and the recipe
and the experiment matrix build settings directly, so no caller restates a default or
writes a command line. The defaults are the thesis configuration (docs/method.md §4-5).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from training.net.backbones import INPUT_SIZE


@dataclass
class TrainSettings:
    labels: str
    data: str = "data/default/latest"
    backbone: str = "efficientnet_b0"
    no_depth: bool = False
    views: int = 1  # 2: the previous crop and move as a second input (training.net.model.two_view_input)
    pretrained: bool = False
    epochs: int = 100
    max_steps: int | None = None
    batch_size: int = 32
    input_size: list[int] = field(default_factory=lambda: list(INPUT_SIZE))
    workers: int = 0  # DataLoader worker processes
    lr: float = 5e-5
    schedule: str = "plateau"  # "plateau" (thesis) or "cosine"
    patience: int = 5
    select: str = "replay"  # best.pt by "replay" gain or val "loss"
    replay_steps: int = 10
    depth_weight: float = 0.8
    max_score: float | None = None
    seed: int = 0
    device: str = "auto"
    out: str = "runs"
    name: str | None = None
    resume: bool = False
    no_progress: bool = False

    @classmethod
    def from_namespace(cls, args) -> "TrainSettings":
        return cls(**{f.name: getattr(args, f.name) for f in dataclasses.fields(cls)})

    def run_config(self) -> dict:
        """What a run records of its settings (checkpoints, config.json): every field but `resume`."""
        return {k: v for k, v in dataclasses.asdict(self).items() if k != "resume"}


DEFAULTS = TrainSettings(labels="")
