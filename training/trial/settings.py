"""What a trial is told, as typed values: the net's arguments (TrialArgs), the run's settings (TrialSettings) and
`activeface-trial`'s flags, made from the fields of TrialCommand (core.settings). Imports no torch.

    from training.trial.settings import TrialArgs, TrialSettings
    settings = TrialSettings(data="/data/policy/latest", out="runs/trials/s0", args=TrialArgs(inputs=("rgb", "depth")))
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

from core.errors import UserError
from core.settings import default_of, option
from schemas.inputs import CELL_FEATURES, DEFAULT_POLICY_INPUTS, check_policy_inputs
from training.trial.targets import TARGETS


class TrialError(UserError, ValueError):
    """A trial was asked for wrongly or its data cannot serve it (the message says which and the fix)."""


@dataclass(frozen=True)
class TrialArgs:
    inputs: tuple[str, ...] = DEFAULT_POLICY_INPUTS
    size: tuple[int, int] = (48, 40)  # H x W of the cached crops
    target: str = "move"
    width: int = 32  # channels of the first convolution (then x2, x3, x4)
    acts_when_lost: bool = False  # trained on undetected cells too: it decides where the face is lost
    soon_weight: float = 0.1  # value and rank targets: final + soon_weight x mean score along the way
    temperature: float = 0.01  # rank target: softmax temperature, in score units (0.01: one point lower -> e^-1 the weight)

    def __post_init__(self):
        object.__setattr__(self, "inputs", check_policy_inputs(self.inputs))
        object.__setattr__(self, "size", tuple(int(n) for n in self.size))
        if self.target not in TARGETS:
            raise ValueError(f"target {self.target!r}: choose one of {TARGETS}")
        if "left" in self.inputs and self.target != "move":
            raise ValueError(f"input 'left' is learned with the move target only (its exact plan per move to go), not {self.target!r}: "
                             "name inputs without it, e.g. --inputs rgb,depth,cell")
        if not all(16 <= n <= 512 for n in self.size) or not 4 <= self.width <= 256 or not 0 <= self.soon_weight <= 10 \
                or not 1e-4 <= self.temperature <= 10:
            raise ValueError(f"trial args out of range: {self}")

    @property
    def channels(self) -> int:
        return 3 * ("rgb" in self.inputs) + ("depth" in self.inputs)

    @property
    def features(self) -> tuple[str, ...]:
        return tuple(n for n in self.inputs if n in CELL_FEATURES)

    @property
    def reads_left(self) -> bool:
        return "left" in self.inputs

    @property
    def takes_last_margin(self) -> bool:
        """Whether the last move's stay margin applies: the net reads `left` (which implies the 9-move `move` target)."""
        return self.reads_left

    @property
    def outputs(self) -> int:
        return 6 if self.target == "axes" else 9

    def to_dict(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


@dataclass(frozen=True)
class TrialSettings:
    data: str
    out: str
    args: TrialArgs = field(default_factory=TrialArgs)
    epochs: int = 3
    batch_size: int = 256
    lr: float = 2e-3
    weight_decay: float = 1e-4
    seed: int = 0
    dagger: int = 0  # on-policy iterations after the first fit
    dagger_epochs: int = 2
    steps: int = 10  # moves per replay walk; the targets plan for as many
    workers: int = 2  # processes building the crop cache
    threads: int = 2  # torch threads
    last_margin: bool = False  # tune the last move's stay margin on the train grids (training.trial.margin); opt-in
    margin_holdout: int = 0  # train scenes left out of the fit, the margin tuned on their grids only (0: on every train grid)
    avoid_lost: bool = False  # walk and fly remembering where the face was lost, never moving back there (RememberingPolicy)
    progress: bool = True

    def __post_init__(self):
        checks = ((self.epochs, 1, 1000, "--epochs"), (self.batch_size, 8, 8192, "--batch-size"), (self.dagger, 0, 20, "--dagger"),
                  (self.dagger_epochs, 1, 1000, "--dagger-epochs"), (self.steps, 1, 50, "--steps"), (self.workers, 0, 64, "--workers"),
                  (self.threads, 1, 256, "--threads"), (self.seed, 0, 2**63 - 1, "--seed"), (self.margin_holdout, 0, 10**6, "--margin-holdout"))
        for value, low, high, flag in checks:
            if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
                raise TrialError(f"{flag} {value!r} is out of range; must be an integer between {low} and {high}")
        if not (math.isfinite(self.lr) and 0 < self.lr <= 1):
            raise TrialError(f"--lr {self.lr!r} must be a finite number in (0, 1]")
        if self.margin_holdout and not self.last_margin:
            raise TrialError("--margin-holdout holds out train scenes to tune the last move's margin on: add --last-margin")
        if self.margin_holdout and not self.args.takes_last_margin:
            raise TrialError("--margin-holdout would hold out train scenes for a margin this net does not take (it needs input "
                             "'left'): add it to --inputs or drop --margin-holdout")
        if self.avoid_lost and self.args.target == "axes":
            raise TrialError("--avoid-lost ranks the 9 moves, which the per-axis target 'axes' does not: use --target move, "
                             "value or rank")
        if self.dagger and self.args.reads_left:
            raise TrialError("--dagger with input 'left' is not supported (a visited state would need its moves to go); "
                             "drop one of them")

    def to_dict(self) -> dict:
        out = asdict(self)
        out["args"] = self.args.to_dict()
        return out


DEFAULT_MATRIX = "runs/trials/matrix"


@dataclass(frozen=True, kw_only=True)
class TrialCommand:
    """`activeface-trial`'s flags; `settings()` turns them into the TrialSettings a trial runs on."""

    data: str = option(help="dataset version folder")
    out: str = option(help="trial folder (trial.pt, trial.json)")
    inputs: str = option(",".join(DEFAULT_POLICY_INPUTS), "comma list of policy inputs (schemas/inputs.py; `cell`: every cell "
                         "feature; `left`: the moves left in the episode, with --target move)")
    size: str = option("x".join(str(n) for n in default_of(TrialArgs, "size")), "crop size H x W the net reads")
    target: str = option(default_of(TrialArgs, "target"), choices=TARGETS)
    soon_weight: float = option(default_of(TrialArgs, "soon_weight"), "value target: weight of the mean score along the way "
                                "(ties toward sooner gains)")
    temperature: float = option(default_of(TrialArgs, "temperature"), "rank target: softmax temperature in score units")
    width: int = option(default_of(TrialArgs, "width"), "channels of the first convolution")
    lost: bool = option(False, "also learn and act where the face is lost (needs a version with undetected crops, e.g. "
                        "configs/policy.toml)")
    epochs: int = option(default_of(TrialSettings, "epochs"))
    batch_size: int = option(default_of(TrialSettings, "batch_size"))
    lr: float = option(default_of(TrialSettings, "lr"), "peak learning rate, one-cycle")
    seed: int = option(default_of(TrialSettings, "seed"))
    dagger: int = option(default_of(TrialSettings, "dagger"), "on-policy iterations after the first fit")
    dagger_epochs: int = option(default_of(TrialSettings, "dagger_epochs"), "epochs per on-policy iteration")
    steps: int = option(default_of(TrialSettings, "steps"), "moves per replay walk")
    workers: int = option(default_of(TrialSettings, "workers"), "processes building the crop cache")
    threads: int = option(default_of(TrialSettings, "threads"), "torch threads")
    last_margin: bool = option(False, "tune the last move's stay margin on the train grids (nets that read `left`; "
                               "training/trial/margin.py)")
    margin_holdout: int = option(default_of(TrialSettings, "margin_holdout"), "with --last-margin: leave this many train scenes "
                                 "(a seeded draw) out of the fit and tune the margin on their grids only; 0: on every train grid")
    avoid_lost: bool = option(False, "remember the cells where the face was lost and never move back onto one: the best "
                              "move that avoids them (replay, live and the env alike; training/offline/walks.py)")
    matrix: str = option(DEFAULT_MATRIX, "experiment matrix path without suffix; '' for none")
    no_progress: bool = option(False, "no progress bars")

    def settings(self) -> TrialSettings:
        try:
            args = TrialArgs(inputs=tuple(n.strip() for n in self.inputs.split(",") if n.strip()), size=parse_size(self.size),
                             target=self.target, width=self.width, acts_when_lost=self.lost, soon_weight=self.soon_weight,
                             temperature=self.temperature)
        except ValueError as exc:
            if isinstance(exc, TrialError) or type(exc).__name__ == "InputError":
                raise
            raise TrialError(f"{exc}; see --help for the ranges") from None
        return TrialSettings(data=self.data, out=self.out, args=args, epochs=self.epochs, batch_size=self.batch_size, lr=self.lr,
                             seed=self.seed, dagger=self.dagger, dagger_epochs=self.dagger_epochs, steps=self.steps,
                             workers=self.workers, threads=self.threads, last_margin=self.last_margin, margin_holdout=self.margin_holdout,
                             avoid_lost=self.avoid_lost, progress=not self.no_progress)


def parse_size(text: str) -> tuple[int, int]:
    try:
        height, width = (int(n) for n in text.lower().split("x"))
    except ValueError:
        raise TrialError(f"--size {text!r} is not H x W, e.g. 48x40") from None
    return height, width
