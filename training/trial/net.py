"""The trial net: a small CNN over the RGB-D crop (and the face pipeline's outputs), its inputs and checkpoints.

    from training.trial.net import TrialArgs, TrialNet, Inputs, save_trial, load_trial, is_trial
    args = TrialArgs(inputs=("rgb", "depth"), size=(48, 40), target="value")
    net = TrialNet(args)
    out = net(*Inputs(args).tensors(rgb_u8, depth_u8, features))   # (B, 9) or (B, 6) for target "axes"

Inputs are named in schemas/inputs.py (privileged ones are refused there). Crops are uint8 at
`size` (training.trial.cache); colour is scaled to about [-2, 2], depth to [0, 1], and the cell
features are standardised with the training set's mean and spread, kept in the checkpoint. A net
that reads `left` (the moves left in the episode) gets it as left / LEFT_SCALE after the features,
and decides per move to go: its `move` target is the exact plan's first move with that many left.

A checkpoint is plain data (torch.load weights_only): {"kind": "trial", "args", "model",
"feature_mean", "feature_std", "dataset_version", "data", "history", "steps", "last_margin", "avoid_lost"}.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn

from core.errors import UserError
from labelers.plan import STAY
from schemas.inputs import InputError
from training.trial.cache import FEATURES
from training.trial.settings import TrialArgs

KIND = "trial"
MEMORY_KIND = "rl-memory"  # a memory actor's checkpoint (training/rl/actor.py): a trial checkpoint with a recurrent part
KINDS = (KIND, MEMORY_KIND)
LEFT_SCALE = 10.0  # `left` is read as left / 10: about [0, 1] for the 10-move walks of replay and live


class TrialCheckpointError(UserError, RuntimeError):
    """A trial checkpoint is missing, unreadable or not what the trial trainer writes."""


@dataclass
class Inputs:
    """uint8 crops and raw features -> the net's float tensors."""

    args: TrialArgs
    feature_mean: np.ndarray = field(default_factory=lambda: np.zeros(0, np.float32))
    feature_std: np.ndarray = field(default_factory=lambda: np.ones(0, np.float32))

    def __post_init__(self):
        self.columns = [FEATURES.index(n) for n in self.args.features]

    def fit_features(self, features: np.ndarray) -> "Inputs":
        chosen = features[:, self.columns].astype(np.float64)
        self.feature_mean = chosen.mean(0).astype(np.float32) if len(chosen) else np.zeros(len(self.columns), np.float32)
        self.feature_std = np.maximum(chosen.std(0), 1e-6).astype(np.float32) if len(chosen) else np.ones(len(self.columns), np.float32)
        return self

    def tensors(self, rgb: np.ndarray | torch.Tensor, depth: np.ndarray | torch.Tensor, features: np.ndarray,
                left: np.ndarray | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, C, H, W) image planes and (B, F) standardised features of a batch: rgb (B, H, W, 3) and depth (B, H, W) uint8,
        and (a net that reads it) `left` (B,), the moves left in each sample's episode."""
        planes = []
        if "rgb" in self.args.inputs:
            planes.append(torch.as_tensor(rgb).permute(0, 3, 1, 2).float().mul_(1 / 64.0).sub_(2.0))
        if "depth" in self.args.inputs:
            planes.append(torch.as_tensor(depth)[:, None].float().mul_(1 / 255.0))
        chosen = (np.asarray(features)[:, self.columns] - self.feature_mean) / self.feature_std
        if self.args.reads_left:
            if left is None:
                raise InputError("this trial net reads 'left' (the moves left in the episode), which this caller does not pass")
            chosen = np.concatenate([chosen, np.asarray(left, np.float32).reshape(-1, 1) / LEFT_SCALE], 1)
        return torch.cat(planes, 1), torch.as_tensor(chosen, dtype=torch.float32)

    def with_left(self, features: torch.Tensor, left: int) -> torch.Tensor:
        """The feature tensor of `tensors` with every sample's moves left set to `left` (a net that reads `left`)."""
        out = features.clone()
        out[:, -1] = left / LEFT_SCALE
        return out


def _block(cin: int, cout: int, stride: int) -> list[nn.Module]:
    return [nn.Conv2d(cin, cout, 3, stride=stride, padding=1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True)]


class TrialNet(nn.Module):
    """4 conv blocks (3 of stride 2: 48x40 -> 6x5), a 3x3 pooled map (where the occluder sits matters), then the
    cell features, then a head. Channels-last: ~2x faster on CPU for these small convolutions (measured)."""

    def __init__(self, args: TrialArgs):
        super().__init__()
        self.args = args
        w = args.width
        if args.channels == 0:
            raise ValueError("a trial net needs a crop input (rgb and/or depth)")
        self.body = nn.Sequential(*_block(args.channels, w, 2), *_block(w, 2 * w, 2), *_block(2 * w, 3 * w, 2),
                                  *_block(3 * w, 4 * w, 1), nn.AdaptiveAvgPool2d(3), nn.Flatten())
        self.head = nn.Sequential(nn.Linear(4 * w * 9 + len(args.features) + args.reads_left, 256), nn.ReLU(inplace=True), nn.Linear(256, args.outputs))
        self.to(memory_format=torch.channels_last)

    def forward(self, images: torch.Tensor, features: torch.Tensor) -> torch.Tensor:
        return self.decide_on(self.look(images), features)

    def look(self, images: torch.Tensor) -> torch.Tensor:
        """(B, 4w x 9) what the conv body makes of the crops (the same for every number of moves left)."""
        return self.body(images.contiguous(memory_format=torch.channels_last))

    def decide_on(self, seen: torch.Tensor, features: torch.Tensor) -> torch.Tensor:
        return self.head(torch.cat([seen, features], 1))


def save_trial(path: Path, net: TrialNet, inputs: Inputs, dataset_version: str, data: str, history: list, steps: int = 10,
               last_margin: float = 0.0, avoid_lost: bool = False) -> Path:
    """`steps`: the moves per walk its targets planned for (a net that reads `left` never saw more); `last_margin`: added to
    stay's output where one move is left (training.trial.margin); `avoid_lost`: it flies with a memory of the cells where
    it saw no face, taking its best move onto none of them (training.offline.walks.RememberingPolicy)."""
    from training.net.checkpoint import save_checkpoint

    return save_checkpoint(path, {"kind": KIND, "args": net.args.to_dict(), "model": net.state_dict(),
                                  "feature_mean": inputs.feature_mean.tolist(), "feature_std": inputs.feature_std.tolist(),
                                  "dataset_version": dataset_version, "data": data, "history": history, "steps": steps,
                                  "last_margin": float(last_margin), "avoid_lost": bool(avoid_lost)})


def checkpoint_state(path: str | Path):
    """The plain-data state in a torch zip archive at `path`, or None for anything else (a legacy pickle is not
    opened: torch would warn about it before any error line)."""
    import zipfile

    try:
        if not zipfile.is_zipfile(path):
            return None
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception:  # not a torch file, damaged, or unsafe
        return None


def is_trial(path: str | Path) -> bool:
    """Whether `path` is a trial checkpoint (a file anything else is: False; load_checkpoint says what it is)."""
    state = checkpoint_state(path)
    return isinstance(state, dict) and state.get("kind") in KINDS


def load_trial(path: str | Path) -> tuple[TrialNet, Inputs, dict]:
    """(net in eval mode, its input builder, the checkpoint's state) of a trial checkpoint."""
    path = Path(path)
    if not path.is_file():
        raise TrialCheckpointError(f"{path}: no trial checkpoint there; train one with `python -m training.trial`")
    import zipfile

    if not zipfile.is_zipfile(path):
        raise TrialCheckpointError(f"{path}: not a trial checkpoint (not a torch zip archive); pass a trial.pt that "
                                   "`python -m training.trial` wrote")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:
        raise TrialCheckpointError(f"{path}: unreadable checkpoint ({type(exc).__name__}); delete it or train again") from exc
    if not isinstance(state, dict) or state.get("kind") not in KINDS or not {"args", "model", "feature_mean", "feature_std"} <= set(state):
        raise TrialCheckpointError(f"{path}: not a checkpoint of `python -m training.trial`")
    try:
        args = TrialArgs(**state["args"])
        net = TrialNet(args)
        net.load_state_dict(state["model"])
    except (TypeError, ValueError, RuntimeError, UserError) as exc:
        raise TrialCheckpointError(f"{path}: its weights or inputs do not fit a trial net ({str(exc).splitlines()[0][:160]})") from exc
    inputs = Inputs(args, np.array(state["feature_mean"], np.float32), np.array(state["feature_std"], np.float32))
    return net.eval(), inputs, state


def trial_state(path: str | Path) -> dict:
    """What the live evaluator reads of a checkpoint, for a trial net: its data, version, a label column name
    (`trial:<target>`) and the spec fields that say how it acts (label_undetected: it decides on lost faces)."""
    net, _, state = load_trial(path)
    return {"config": {"data": state["data"]}, "dataset_version": state["dataset_version"], "label_column": "rl:memory" if state["kind"] == MEMORY_KIND else f"trial:{net.args.target}",
            "spec": {"label_undetected": net.args.acts_when_lost, "rule": "trial"}}


def decide(net: TrialNet, out: torch.Tensor) -> np.ndarray:
    """(B, 2) moves (dh, dv) from the net's outputs: argmax of 9 moves (stay first wins exact ties), or per axis."""
    from labelers.plan import MOVES

    out = out.float()
    if net.args.target == "axes":
        return np.stack([out[:, :3].argmax(1).numpy() - 1, out[:, 3:].argmax(1).numpy() - 1], 1)
    return MOVES[out.argmax(1).numpy()]




def with_stay_margin(out: torch.Tensor, margin: float) -> torch.Tensor:
    """The net's (B, 9) outputs with `margin` added to stay's (the last move's stay margin, training.trial.margin)."""
    if not margin:
        return out
    out = out.float().clone()
    out[:, STAY] += margin
    return out


def moves_of(net: TrialNet, outputs: np.ndarray, last_margin: float = 0.0) -> np.ndarray:
    """Moves from the net's raw outputs on a split (training.trial.fit.outputs_on): (N, 2) for a net that does not read
    `left`; (steps + 1, N, 2) for one that does, row k with k moves to go, row 0 stay, row 1 with `last_margin`."""
    if not net.args.reads_left:
        return decide(net, torch.from_numpy(outputs[0]))
    moves = np.zeros((*outputs.shape[:2], 2), np.int64)
    for left in range(1, len(outputs)):
        row = torch.from_numpy(outputs[left])
        moves[left] = decide(net, with_stay_margin(row, last_margin) if left == 1 else row)
    return moves


def ranked_moves(out: torch.Tensor) -> np.ndarray:
    """(B, 9) indices into MOVES of a 9-output net's moves, best first (stay first among exact ties, as `decide`)."""
    return torch.sort(out.float(), dim=1, descending=True, stable=True).indices.numpy().astype(np.int8)


def ranks_of(net: TrialNet, outputs: np.ndarray, last_margin: float = 0.0) -> np.ndarray:
    """`moves_of` as rankings: (L, N, 9) indices into MOVES, best first; L = 1 for a net that does not read `left`, else
    steps + 1 (row k with k moves to go, row 0 stay only, row 1 with `last_margin`)."""
    if not net.args.reads_left:
        return ranked_moves(torch.from_numpy(outputs[0]))[None]
    ranked = np.tile(np.arange(9, dtype=np.int8), (*outputs.shape[:2], 1))
    for left in range(1, len(outputs)):
        row = torch.from_numpy(outputs[left])
        ranked[left] = ranked_moves(with_stay_margin(row, last_margin) if left == 1 else row)
    return ranked
