"""What `activeface-replay` is told, as one typed value; its flags are made from these fields (core.settings).

    from training.offline.settings import ReplaySettings
    settings = ReplaySettings(data="data/policy/latest", policies="stay,parallax")
"""

from __future__ import annotations

from dataclasses import dataclass

from core.settings import option


@dataclass(frozen=True)
class ReplaySettings:
    data: str | None = option(None, "dataset version (default: the checkpoint's)", show_default=False)
    checkpoint: str | None = option(None, "a train.py checkpoint for the 'model' policy", show_default=False)
    policies: str | None = option(None, "comma list (default: stay,random,grid-oracle,grid-optimal,labels:all,parallax, and model "
                                  "with --checkpoint)", show_default=False)
    steps: int = option(10, "moves per walk")
    split: str = option("val", "scenes to replay")
    seed: int = option(0, "seed of the random policy")
    workers: int = option(1, "processes decoding the recorded crops")
    media: int = option(0, "also draw, for the first N scenes, every policy's walk from the start nearest the centre that shows "
                        "a face on the score landscape (with the optimum's path and label arrows), and the recorded crops along "
                        "it as video and filmstrip (0: none)", metavar="N")
    media_labels: str | None = option(None, "label column whose moves the landscape shows (default: the checkpoint's, else plan, "
                                      "else the first)", metavar="COLUMN", show_default=False)
    rerun: int = option(0, "also log, for the first N scenes, every policy's walk from the same start to a Rerun recording, "
                        "<out>/walks.rrd: the score grid as an image, the walks and the label moves as arrows, the recorded crops "
                        "and score per step (needs rerun-sdk; 0: none)", metavar="N")
    out: str | None = option(None, "output folder (default: runs/replay/<checkpoint run or baselines>)", show_default=False)
    no_progress: bool = option(False, "no progress bars")
