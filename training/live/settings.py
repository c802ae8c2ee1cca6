"""What `activeface-eval` is told, as one typed value; its flags are made from these fields (core.settings).

    from training.live.settings import EvalSettings
    settings = EvalSettings(checkpoint="runs/policy/best.pt", episodes=20)   # training.live.evaluator.evaluate(settings)
"""

from __future__ import annotations

from dataclasses import dataclass

from core.engines import ENGINES
from core.settings import option
from training.live.policies import POLICIES

START_MODES = ("center", "cell", "random", "any")  # where an episode starts: training.live.episodes.start_offset


@dataclass(frozen=True)
class EvalSettings:
    checkpoint: str | None = option(None, "a train.py or trial checkpoint; needed for the 'model' policy", show_default=False)
    data: str | None = option(None, "dataset version (default: the one the checkpoint was trained on)", show_default=False)
    transfer: bool = option(False, "fly the checkpoint in the val world of another version (--data) whose humans come from "
                            "another source than its training version's, e.g. a policy trained on generated identities on the thesis pack")
    episodes: int = option(500)
    steps: int = option(10, "moves per episode")
    scenario: str | None = option(None, "scenario pack name or *.toml (default: the dataset's)", show_default=False)
    start: str = option("center", "center: face-aligned start; cell: a centre cell of the recorded grid, where replay's "
                        "centre walks start; random: anywhere in the grid; these redraw the placement until the start view "
                        "shows a face (--redraws). any: the centre as drawn, face or not", choices=START_MODES)
    redraws: int = option(20, "most placements redrawn per episode for a detected start")
    step_size: float | None = option(None, "metres per move (default: the grid spacing)", show_default=False)
    policies: str = option("model,stay,random,oracle,parallax", f"comma list from {sorted(POLICIES)}, or package.module:Name of "
                           "your own policy (an object with decide())")
    seed: int = option(0)
    workers: int = option(2, "episode worker processes")
    engine: str = option("local", "local process pool, or Ray actors (local instance, or RAY_ADDRESS)", choices=tuple(ENGINES))
    media: int = option(0, "also write, for the first N episodes, every policy's camera video (MP4), crop filmstrip and a "
                        "side-by-side figure, and media/index.html to look at them (0: none)", metavar="N")
    rerun: int = option(0, "also log the first N episodes to a Rerun recording, <out>/episodes.rrd: the camera in 3D with the "
                        "face and occluders as boxes, its frames, the crops, score and detection per step (needs rerun-sdk; 0: none)",
                        metavar="N")
    out: str | None = option(None, "output folder (default: runs/eval/<scenario>-<run>)", show_default=False)
    no_progress: bool = option(False, "no progress bars")
