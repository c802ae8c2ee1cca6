"""The training recipes `make policy` and `make experiments` run: a trial net, or HydraNet on label columns.

    from training.recipes.book import RECIPES
    RECIPES["trial"].trial_settings(data, out, seed=0, progress=False)   # -> training.trial TrialSettings
    RECIPES["cpu"].train_settings(data=..., out=..., name=...)            # -> training.fit TrainSettings
"""

from __future__ import annotations

from dataclasses import dataclass

from core.errors import UserError
from schemas.inputs import DEFAULT_POLICY_INPUTS
from training.fit.settings import TrainSettings


@dataclass(frozen=True)
class Recipe:
    backbone: str
    depth: bool
    input_size: tuple[int, int]
    batch_size: int
    lr: float
    schedule: str
    epochs: int
    patience: int
    select: str
    workers: int  # DataLoader workers (and replay decoders)
    labels: str = "ec"
    views: int = 1  # 2: the previous crop and move as well
    episodes: int = 300
    steps: int = 10
    eval_workers: int = 2
    policies: str = "model,stay,random,oracle,parallax"

    def train_settings(self, **run) -> TrainSettings:
        """The trainer's settings for this recipe; `run` adds the run's own (data, out, name, resume, ...)."""
        return TrainSettings(labels=self.labels, backbone=self.backbone, no_depth=not self.depth, input_size=list(self.input_size),
                             batch_size=self.batch_size, lr=self.lr, schedule=self.schedule, epochs=self.epochs,
                             patience=self.patience, select=self.select, workers=self.workers, views=self.views, **run)


@dataclass(frozen=True)
class TrialRecipe:
    """A trial net (training/trial): cached RGB-D crops, a small CNN, exact move values; replayed as it trains."""

    inputs: tuple[str, ...] = DEFAULT_POLICY_INPUTS  # crops, the face pipeline's outputs, the moves left (schemas/inputs.py)
    size: tuple[int, int] = (48, 40)
    target: str = "move"
    epochs: int = 3
    dagger: int = 0
    dagger_epochs: int = 2
    lost: bool = False
    rl: str = ""  # "memory": then the memory actor trained on the grids from the trial net (activeface-rl memory), flown live
    episodes: int = 300
    steps: int = 10
    eval_workers: int = 2
    policies: str = "model,stay,random,oracle,parallax"

    def trial_settings(self, data: str, out: str, seed: int, progress: bool):
        from training.trial.settings import TrialArgs, TrialSettings

        args = TrialArgs(inputs=self.inputs, size=self.size, target=self.target, acts_when_lost=self.lost)
        return TrialSettings(data=data, out=out, args=args, epochs=self.epochs, dagger=self.dagger, dagger_epochs=self.dagger_epochs,
                             steps=self.steps, seed=seed, progress=progress)


RECIPES = {
    # training/trial: measured against the cpu recipe and its variants in docs/results.md ("Depth in, move values out")
    "trial": TrialRecipe(),
    # the trial net, then a GRU memory trained on top of it by policy gradient on the train grids (issue 43, docs/results.md)
    "memory": TrialRecipe(rl="memory"),
    # 2 CPU cores: chosen on measured train speed and 1-epoch replay gain (docs/results.md, "A policy on 2 CPU cores");
    # plan labels, one view: measured side by side against ec and two views (docs/results.md, "Past the oracle")
    "cpu": Recipe(backbone="mobilenet_v3_small", depth=False, input_size=(80, 64), batch_size=64, lr=1e-3,
                  schedule="cosine", epochs=5, patience=5, select="replay", workers=1, labels="plan"),
    # docs/method.md §4-5, unchanged: EfficientNet-B0 + depth head at 160x128, Adam 5e-5, plateau schedule
    "thesis": Recipe(backbone="efficientnet_b0", depth=True, input_size=(160, 128), batch_size=32, lr=5e-5,
                     schedule="plateau", epochs=100, patience=5, select="loss", workers=2),
}


class RecipeError(UserError, ValueError):
    """A stage of the recipe failed or was asked for wrongly (the message names it)."""
