"""What the RL trainers share: the imitation actor's head and conv features, the held-out split, resuming, the replay
record of the chosen actor and its learning curve.

    from training.rl.shared import GridBatch, Head, held_out_rows, replay_record
    fit, held = held_out_rows(scenes=600, holdout=60, seed=0)     # grid rows trained on / selected on, a seeded draw
"""

from __future__ import annotations

import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from core.seeds import RL_HOLDOUT
from labelers.plan import STAY
from training.rl.settings import RLError
from training.trial.net import LEFT_SCALE


class Head:
    """The trial net's head split at its first layer, so that the crops' part is computed once per cell and the moves
    left are added per k: logits_k = W2 relu(W1 [seen, features] + w_left k / 10 + b1) + b2."""

    def __init__(self, net):
        self.net = net
        self.first, self.last = net.head[0], net.head[2]
        self.reads_left = net.args.reads_left

    def _base(self, seen: torch.Tensor, features: torch.Tensor) -> torch.Tensor:
        """W1 [seen, features] + b1: the part of the first layer that does not depend on the moves left."""
        weight = self.first.weight
        return F.linear(torch.cat([seen, features], 1), weight[:, :weight.shape[1] - self.reads_left], self.first.bias)

    def _out(self, base: torch.Tensor, left: int, margin: float) -> torch.Tensor:
        hidden = base + self.first.weight[:, -1] * (left / LEFT_SCALE) if self.reads_left else base
        out = self.last(torch.relu(hidden))
        return out + margin * F.one_hot(torch.tensor(STAY), 9) if left == 1 and margin else out

    def at(self, seen: torch.Tensor, features: torch.Tensor, left: int, margin: float) -> torch.Tensor:
        """(N, 9) the outputs with `left` moves to go, stay's + `margin` with one left."""
        return self._out(self._base(seen, features), left, margin)

    def logits(self, seen: torch.Tensor, features: torch.Tensor, steps: int, margin: float) -> torch.Tensor:
        """(steps + 1, N, 9): row k the outputs with k moves to go (row 0 unused), stay's + `margin` with one left.
        The crops' part of the first layer is computed once."""
        base = self._base(seen, features)
        return torch.stack([torch.zeros(len(seen), 9)] + [self._out(base, k, margin) for k in range(1, steps + 1)])


class GridBatch:
    """The train split's detected cells, their conv features once, and the grids to walk them on."""

    def __init__(self, net, inputs, data, batch: int = 1024, progress: bool = True):
        from tqdm import tqdm

        self.data = data
        cells = np.flatnonzero(data.detected)
        self.index = np.full(data.grids.shape, -1, np.int64)
        self.index[data.s[cells], data.y[cells], data.x[cells]] = np.arange(len(cells))
        seen, features = [], []
        left = np.ones(len(data.s), np.int64) if net.args.reads_left else None
        with torch.no_grad(), tqdm(total=len(cells), desc="conv features", unit="crop", disable=not progress) as bar:
            for first in range(0, len(cells), batch):
                chunk = cells[first:first + batch]  # sorted: read in file order
                images, feats, _ = data.batch(chunk, inputs, left)
                seen.append(net.look(images))
                features.append(feats[:, :feats.shape[1] - net.args.reads_left])
                bar.update(len(chunk))
        self.seen, self.features = torch.cat(seen), torch.cat(features)
        self.score = torch.as_tensor(data.grids.score, dtype=torch.float32)
        self.detected = torch.as_tensor(data.grids.detected)

    def cells_of(self, scenes: np.ndarray) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
        """(rows into seen, (b, y, x) of those cells in a batch of `scenes`)."""
        local = self.index[scenes]
        b, y, x = np.nonzero(local >= 0)
        return local[b, y, x], (b, y, x)


def start_mask(grids, scenes: np.ndarray, border: int) -> np.ndarray:
    """(len(scenes), rows, cols) bool: the detected interior starts of those grid rows, as replay has them."""
    _, rows, cols = grids.shape
    mask = np.zeros((len(scenes), rows, cols), bool)
    mask[:, border:rows - border, border:cols - border] = True
    return mask & grids.detected[scenes]


def held_out_rows(scenes: int, holdout: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(fit grid rows, held-out grid rows) of a train split of `scenes` scenes: one seeded draw for every RL trainer."""
    if holdout >= scenes:
        raise RLError(f"--holdout {holdout} leaves nothing to train on: the train split has {scenes} scenes")
    order = np.random.default_rng([seed, RL_HOLDOUT]).permutation(scenes)
    return np.sort(order[holdout:]), np.sort(order[:holdout])


def frozen_copy(net):
    """A copy of `net` in eval mode that no gradient reaches: the imitation policy the KL term is measured against."""
    import copy

    frozen = copy.deepcopy(net).eval()
    for p in frozen.parameters():
        p.requires_grad_(False)
    return frozen


def state_copy(module: torch.nn.Module) -> dict:
    """A detached copy of a module's weights: the best so far, kept while training goes on."""
    return {k: v.detach().clone() for k, v in module.state_dict().items()}


def check_resumed(saved_settings, settings, path: Path) -> None:
    """Refuse to resume from a state file that another run's settings wrote."""
    if saved_settings != asdict(settings):
        raise RLError(f"{path} was written by a run with other settings; delete it to start over, or rerun with the same flags")


def resumed_state(path: Path, settings) -> dict | None:
    """The state file at `path` of an interrupted run with these settings, or None when there is none."""
    if not path.is_file():
        return None
    state = torch.load(path, map_location="cpu", weights_only=True)
    check_resumed(state.get("settings"), settings, path)
    return state


def check_actor(net, state: dict, version, checkpoint: str) -> None:
    """Refuse, naming the fix, a trial net this fine-tune cannot serve."""
    args = net.args
    if args.target != "move":
        raise RLError(f"{checkpoint}: a trial net with the {args.target!r} target; fine-tuning trains the logits of the 'move' "
                      "target (train one with `activeface-trial --target move`, or `make policy`)")
    if args.acts_when_lost or state.get("avoid_lost"):
        raise RLError(f"{checkpoint}: a net that acts where the face is lost or remembers lost cells; the exact return here "
                      "serves nets that undo a lost view (train without --lost and --avoid-lost)")
    if state.get("dataset_version") != version.info.version:
        raise RLError(f"{checkpoint} was trained on {state.get('dataset_version')}, not on {version.info.version} at {version.path}; "
                      "fine-tune it on its own version")


def replay_record(method: str, settings, version, args, replay_policy, best: dict, curve: list[dict], clock: float,
                  title: str, workers: int = 2, **extra) -> dict:
    """Replay the chosen actor on the val grids (training.trial.replay.ReplayBench; `replay_policy(val)` makes its replay
    policy), print the line, write <out>/<method>.json (with `extra`: its costs) and the learning curve; the record.
    `clock`: the run's perf_counter at its start."""
    from core.files import json_text, write_text_atomic
    from training.trial.fit import SplitData
    from training.trial.replay import REPLAY_BORDER, ReplayBench

    val = SplitData(version, "val", args, settings.steps, workers, not settings.no_progress, REPLAY_BORDER)
    bench = ReplayBench(val, settings.steps)
    replayed = bench.score(replay_policy(val))
    print(bench.line(best["update"], replayed), flush=True)
    out = Path(settings.out)
    record = {"method": method, "settings": asdict(settings), "dataset": version.info.version, "data": str(version.path),
              **extra, "seconds": round(time.perf_counter() - clock, 1),
              "selected": {k: v for k, v in best.items() if k in ("update", "gain")}, "curve": curve,
              "baselines": bench.baselines, "replay": replayed}
    write_text_atomic(out / f"{method}.json", json_text(record))
    write_curve(out, curve, title)
    return record


def write_curve(out: Path, curve: list[dict], title: str) -> None:
    """<out>/curve.csv and curve.png: env steps against the replay gain on held-out train scenes."""
    from core.figures import pyplot, save_figure
    from core.files import write_text_atomic

    lines = ["update,env_steps,held_out_gain"] + [f"{r['update']},{r['env_steps']},{r['held_out_gain']:.6f}" for r in curve]
    write_text_atomic(out / "curve.csv", "\n".join(lines) + "\n")
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 3.4))
    ax.plot([r["env_steps"] for r in curve], [100 * r["held_out_gain"] for r in curve], marker=".")
    ax.set_xlabel("env steps (walk moves)")
    ax.set_ylabel("replay gain over stay, held-out train scenes (points)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    save_figure(fig, out / "curve.png")
