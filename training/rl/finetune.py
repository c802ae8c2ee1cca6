"""The imitation net fine-tuned by RL: its decision head trained on the train grids for the exact expected final score.

    from training.rl.finetune import FinetuneSettings, run_finetune
    record = run_finetune(FinetuneSettings(data="/data/policy/latest", checkpoint="runs/policy/trial.pt", out="runs/rl/finetune"))

The actor starts as `trial.pt` (a trial net with the `move` target, the one `make policy` trains by imitating
the exact plan's first move). Its conv body stays as it is; its head is trained to maximise the expected
final true-identity score of its own walks over the train grids, from every detected interior start,
under its own softmax policy, minus `kl` times its KL divergence from the imitation policy. The expectation
is exact, not sampled (training.rl.expected: a value-baselined policy gradient with the baseline and the
return computed over every path at once), so one update costs one pass over a batch of scenes. Every
`eval_every` updates the deterministic policy it flies (the argmax) is walked over held-out train scenes
(never the val grids); the best is kept. The result is a trial checkpoint, so replay, `activeface-eval`, the env and
the grid env fly it as they fly `trial.pt`; its val replay and learning curve go to <out>/finetune.json,
curve.csv and curve.png. Interrupted, it resumes from <out>/finetune-state.pt.
"""

from __future__ import annotations

import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from core.seeds import RL_HOLDOUT, RL_ORDER
from labelers.plan import STAY
from training.rl.expected import expected_final, one_hot_moves
from training.rl.settings import FinetuneSettings, RLError
from training.trial.net import LEFT_SCALE

STATE_FILE = "finetune-state.pt"


class Head:
    """The trial net's head split at its first layer, so that the crops' part is computed once per cell and the moves
    left are added per k: logits_k = W2 relu(W1 [seen, features] + w_left k / 10 + b1) + b2."""

    def __init__(self, net):
        self.net = net
        self.first, self.last = net.head[0], net.head[2]
        self.reads_left = net.args.reads_left

    def at(self, seen: torch.Tensor, features: torch.Tensor, left: int, margin: float) -> torch.Tensor:
        """(N, 9) the outputs with `left` moves to go, stay's + `margin` with one left."""
        weight = self.first.weight
        cut = weight.shape[1] - self.reads_left
        hidden = F.linear(torch.cat([seen, features], 1), weight[:, :cut], self.first.bias)
        if self.reads_left:
            hidden = hidden + weight[:, cut] * (left / LEFT_SCALE)
        out = self.last(torch.relu(hidden))
        return out + margin * F.one_hot(torch.tensor(STAY), 9) if left == 1 and margin else out

    def logits(self, seen: torch.Tensor, features: torch.Tensor, steps: int, margin: float) -> torch.Tensor:
        """(steps + 1, N, 9): row k the outputs with k moves to go (row 0 unused), stay's + `margin` with one left.
        The crops' part of the first layer is computed once."""
        weight = self.first.weight
        cut = weight.shape[1] - self.reads_left
        base = F.linear(torch.cat([seen, features], 1), weight[:, :cut], self.first.bias)
        rows = [torch.zeros(len(seen), 9)]
        for k in range(1, steps + 1):
            hidden = base + weight[:, cut] * (k / LEFT_SCALE) if self.reads_left else base
            out = self.last(torch.relu(hidden))
            rows.append(out + margin * F.one_hot(torch.tensor(STAY), 9) if k == 1 and margin else out)
        return torch.stack(rows)


def spread(values: torch.Tensor, where: np.ndarray, shape: tuple[int, ...], fill: float = 0.0) -> torch.Tensor:
    """(steps + 1, *shape, 9) from per-cell rows (steps + 1, N, 9) at the cells `where` (a tuple of index arrays)."""
    out = torch.full((values.shape[0], *shape, values.shape[-1]), fill, dtype=values.dtype)
    out[(slice(None), *[torch.as_tensor(w) for w in where])] = values
    return out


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


class Finetune:
    def __init__(self, settings: FinetuneSettings, net, inputs, state: dict, data):
        self.settings, self.net, self.state = settings, net, state
        self.margin = float(state.get("last_margin", 0.0))
        self.batch = GridBatch(net, inputs, data, progress=not settings.no_progress)
        scenes = len(data.grids.scene_ids)
        if settings.holdout >= scenes:
            raise RLError(f"--holdout {settings.holdout} leaves nothing to train on: the train split has {scenes} scenes")
        order = np.random.default_rng([settings.seed, RL_HOLDOUT]).permutation(scenes)
        self.held, self.fit = np.sort(order[:settings.holdout]), np.sort(order[settings.holdout:])
        self.border = settings.border
        self.head = Head(net)
        self.reference = Head(_frozen_copy(net))
        self.params = list(net.head.parameters())
        self.optimiser = torch.optim.Adam(self.params, lr=settings.lr)

    def _logits(self, head: Head, rows: np.ndarray) -> torch.Tensor:
        return head.logits(self.batch.seen[rows], self.batch.features[rows], self.settings.steps, self.margin)

    def update(self, scenes: np.ndarray) -> dict:
        steps = self.settings.steps
        rows, where = self.batch.cells_of(scenes)
        log_probs = torch.log_softmax(self._logits(self.head, rows), -1)
        with torch.no_grad():
            reference = torch.log_softmax(self._logits(self.reference, rows), -1)
        probs = spread(log_probs.exp(), where, (len(scenes), *self.batch.score.shape[1:]))
        value = expected_final(self.batch.score[scenes], self.batch.detected[scenes], probs, steps)
        expected = value[steps][torch.as_tensor(start_mask(self.data_grids, scenes, self.border))].mean()
        kl = (log_probs.exp() * (log_probs - reference)).sum(-1)[1:].mean()
        loss = -expected + self.settings.kl * kl
        self.optimiser.zero_grad(set_to_none=True)
        loss.backward()
        self.optimiser.step()
        return {"expected": float(expected.detach()), "kl": float(kl.detach())}

    @property
    def data_grids(self):
        return self.batch.data.grids

    @torch.no_grad()
    def held_out_gain(self) -> float:
        """Mean final score over the start's, of the argmax policy walked from the held-out scenes' detected interior starts."""
        steps = self.settings.steps
        rows, where = self.batch.cells_of(self.held)
        probs = spread(one_hot_moves(self._logits(self.head, rows).argmax(-1)), where, (len(self.held), *self.batch.score.shape[1:]))
        grids = self.data_grids
        score = torch.as_tensor(grids.score[self.held])
        value = expected_final(score, torch.as_tensor(grids.detected[self.held]), probs, steps)
        start = torch.as_tensor(start_mask(grids, self.held, self.border))
        return float(value[steps][start].mean() - score[start].mean())


def _frozen_copy(net):
    import copy

    frozen = copy.deepcopy(net).eval()
    for p in frozen.parameters():
        p.requires_grad_(False)
    return frozen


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


def run_finetune(settings: FinetuneSettings, net=None) -> dict:
    """Fine-tune, select on held-out train scenes, replay on the val grids; writes <out>/trial.pt and finetune.json."""
    from core.files import json_text, write_text_atomic
    from schemas.info import open_version
    from training.net.checkpoint import save_checkpoint
    from training.trial.fit import SplitData, policy_on
    from training.trial.net import load_trial, save_trial
    from training.trial.replay import REPLAY_BORDER, ReplayBench
    from training.trial.settings import TrialSettings

    torch.set_num_threads(settings.threads)
    torch.manual_seed(settings.seed)
    clock = time.perf_counter()
    version = open_version(settings.data)
    net, inputs, state = load_trial(settings.checkpoint)
    check_actor(net, state, version, settings.checkpoint)
    train = SplitData(version, "train", net.args, settings.steps, settings.workers, not settings.no_progress)
    job = Finetune(settings, net, inputs, state, train)
    out = Path(settings.out)
    out.mkdir(parents=True, exist_ok=True)
    prepared = round(time.perf_counter() - clock, 1)
    curve, update, best = [], 0, None
    saved = out / STATE_FILE
    if saved.is_file():
        resumed = torch.load(saved, map_location="cpu", weights_only=True)
        if resumed.get("settings") != asdict(settings):
            raise RLError(f"{saved} was written by a run with other settings; delete it to start over, or rerun with the same flags")
        net.head.load_state_dict(resumed["head"])
        job.optimiser.load_state_dict(resumed["optimiser"])
        curve, update, best = resumed["curve"], resumed["update"], resumed["best"]
        print(f"resumed at update {update} from {saved}", flush=True)
    if not curve:
        curve.append({"update": 0, "env_steps": 0, "held_out_gain": job.held_out_gain(), "expected": None, "kl": 0.0})
        best = {"update": 0, "gain": curve[0]["held_out_gain"], "head": _head_copy(net)}
        print(f"update 0 (the imitation net): held-out train gain {100 * curve[0]['held_out_gain']:+.2f}", flush=True)
    per_update = int(start_mask(job.data_grids, job.fit, job.border).sum() * settings.steps / len(job.fit) * settings.scenes)
    from tqdm import tqdm

    started = time.perf_counter()
    with tqdm(total=settings.updates, initial=update, desc="fine-tune", unit="update", disable=settings.no_progress) as bar:
        while update < settings.updates:
            rng = np.random.default_rng([settings.seed, RL_ORDER, update])  # per update: a resumed run draws what it would have
            row = job.update(np.sort(rng.choice(job.fit, min(settings.scenes, len(job.fit)), replace=False)))
            update += 1
            bar.update(1)
            bar.set_postfix(expected=f"{row['expected']:.4f}", kl=f"{row['kl']:.3f}")
            if update % settings.eval_every == 0 or update == settings.updates:
                gain = job.held_out_gain()
                curve.append({"update": update, "env_steps": update * per_update, "held_out_gain": gain, **row})
                if gain > best["gain"]:
                    best = {"update": update, "gain": gain, "head": _head_copy(net)}
                save_checkpoint(saved, {"settings": asdict(settings), "head": net.head.state_dict(),
                                        "optimiser": job.optimiser.state_dict(), "curve": curve, "update": update, "best": best})
                tqdm.write(f"update {update}: held-out train gain {100 * gain:+.2f} (best {100 * best['gain']:+.2f} at {best['update']}), "
                           f"expected {row['expected']:.4f}, kl {row['kl']:.3f}")
    trained = round(time.perf_counter() - started, 1)
    net.head.load_state_dict(best["head"])
    net.eval()
    history = list(state.get("history", [])) + [{"rl": "finetune", "update": best["update"], "held_out_gain": best["gain"]}]
    save_trial(out / "trial.pt", net, inputs, version.info.version, str(version.path), history, state.get("steps", settings.steps),
               last_margin=job.margin, avoid_lost=False)
    val = SplitData(version, "val", net.args, settings.steps, settings.workers, not settings.no_progress, REPLAY_BORDER)
    bench = ReplayBench(val, settings.steps)
    replayed = bench.score(policy_on(net, inputs, val, TrialSettings(data=settings.data, out=settings.out, args=net.args,
                                                                    steps=settings.steps), job.margin))
    print(bench.line(best["update"], replayed), flush=True)
    record = {"method": "finetune", "settings": asdict(settings), "dataset": version.info.version, "data": str(version.path),
              "prepare_seconds": prepared, "train_seconds": trained, "seconds": round(time.perf_counter() - clock, 1),
              "env_steps_per_update": per_update, "selected": {k: v for k, v in best.items() if k != "head"},
              "curve": curve, "baselines": bench.baselines, "replay": replayed}
    write_text_atomic(out / "finetune.json", json_text(record))
    write_curve(out, curve, "fine-tune of the imitation net")
    saved.unlink(missing_ok=True)
    return record


def _head_copy(net) -> dict:
    return {k: v.detach().clone() for k, v in net.head.state_dict().items()}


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
