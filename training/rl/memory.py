"""A memory policy learned by RL on the recorded grids: the imitation net plus a GRU over the episode's own views and moves.

    from training.rl.memory import MemorySettings, run_memory
    record = run_memory(MemorySettings(data="/data/policy/latest", checkpoint="runs/policy/trial.pt", out="runs/rl/memory"))

The actor is `trial.pt` (imitation of the exact plan's first move) with a recurrent part: each step a GRU reads what
the drone itself saw (the conv features of the crop, squeezed; the face pipeline's outputs; whether a face showed),
the move it made and the moves left, and adds a correction to the net's move logits (zero at the start: the actor
begins as the imitation net). The conv body stays frozen; the head and the recurrent part are trained by policy
gradient on sampled walks over the train grids: `group` walks from each start, the final true score as the return and
the mean of the other walks from the same start as the baseline (leave-one-out REINFORCE), plus `kl` times the KL
divergence from the imitation policy. Where the face is lost it undoes the last move, as the imitation net does, and
remembers what it saw. Interrupted, it resumes from <out>/memory-state.pt. Selected on held-out train scenes by its deterministic (argmax) walks; replayed on the val
grids through training.trial.replay.ReplayBench; flown live as the `model` policy (training.rl.actor.MemoryPolicy).
"""

from __future__ import annotations

import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from core.seeds import RL_ORDER
from labelers.plan import MOVES
from training.rl.settings import MemorySettings
from training.rl.shared import (
    GridBatch,
    Head,
    check_actor,
    frozen_copy,
    held_out_rows,
    replay_record,
    resumed_state,
    start_mask,
    state_copy,
)
from training.trial.net import LEFT_SCALE, MEMORY_KIND

STATE_FILE = "memory-state.pt"
SQUEEZE = 32  # the conv features squeezed to this many numbers for the GRU
HIDDEN = 64


class Memory(nn.Module):
    """GRU over (squeezed conv features, pipeline outputs, detected, last move one-hot, moves left) -> a logit correction."""

    def __init__(self, seen: int, features: int):
        super().__init__()
        self.seen_width, self.feature_width = seen, features  # what it reads: the conv features' and the pipeline outputs' sizes
        self.squeeze = nn.Linear(seen, SQUEEZE)
        self.cell = nn.GRUCell(SQUEEZE + features + 1 + len(MOVES) + 1, HIDDEN)
        self.out = nn.Linear(HIDDEN, len(MOVES))
        nn.init.zeros_(self.out.weight)
        nn.init.zeros_(self.out.bias)

    def step(self, hidden, seen, features, detected, last_move, left: float):
        """(new hidden, (B, 9) logit correction); last_move: (B,) indices into MOVES of the move that led here."""
        x = torch.cat([torch.relu(self.squeeze(seen)) * detected[:, None], features, detected[:, None],
                       F.one_hot(last_move, len(MOVES)).float(), torch.full_like(detected[:, None], left / LEFT_SCALE)], 1)
        hidden = self.cell(x, hidden)
        return hidden, self.out(hidden)


def undo_index(moved: torch.Tensor) -> torch.Tensor:
    """(W,) indices into MOVES of the moves that undo `moved` (W, 2)."""
    from training.rl.grid_env import undo_moves

    return torch.as_tensor(undo_moves(moved.numpy()))


class Walker:
    """Walks of the memory actor over a split's grids, on the conv features cached per detected cell (GridBatch)."""

    def __init__(self, batch: GridBatch, head: Head, memory: Memory, margin: float, steps: int, reference: Head | None = None):
        self.batch, self.head, self.memory, self.margin, self.steps, self.reference = batch, head, memory, margin, steps, reference
        grids = batch.data.grids
        self.score, self.detected = torch.as_tensor(grids.score), torch.as_tensor(grids.detected)
        self.index = torch.as_tensor(batch.index)
        self.hidden = torch.zeros(0, HIDDEN)

    def decide(self, s, y, x, moved: torch.Tensor, left: int, rng: torch.Generator | None):
        """(action indices (W,), their log-probabilities (0 where the face is lost and the move is undone), the KL sum
        from the imitation policy over the deciding walks, how many decided); updates the walks' memory."""
        from training.rl.grid_env import move_index

        if len(self.hidden) != len(s) or left == self.steps:
            self.hidden = torch.zeros(len(s), HIDDEN)
        detected = self.detected[s, y, x]
        row = self.index[s, y, x].clamp(min=0)
        seen = self.batch.seen[row] * detected[:, None]
        features = self.batch.features[row] * detected[:, None]
        last = torch.as_tensor(move_index(moved[:, 0].numpy(), moved[:, 1].numpy()))
        self.hidden, correction = self.memory.step(self.hidden, seen, features, detected.float(), last, left)
        logits = self.head.at(seen, features, left, self.margin) + correction
        log_probs = torch.log_softmax(logits, -1)
        action = logits.argmax(1) if rng is None else torch.multinomial(log_probs.exp().detach(), 1, generator=rng)[:, 0]
        action = torch.where(detected, action, undo_index(moved))
        log_prob = torch.where(detected, log_probs.gather(1, action[:, None])[:, 0], torch.zeros(len(s)))
        kl = torch.zeros(())
        if self.reference is not None and detected.any():
            with torch.no_grad():
                reference = torch.log_softmax(self.reference.at(seen[detected], features[detected], left, self.margin), -1)
            kl = (log_probs[detected].exp() * (log_probs[detected] - reference)).sum()
        return action, log_prob, kl, int(detected.sum())

    def walk(self, start: np.ndarray, rng: torch.Generator | None) -> dict:
        """Walk every start `steps` moves: sampled from the policy with `rng`, else argmax. {final (W,), log_prob (W,), kl}."""
        _, rows, cols = self.score.shape
        s, y, x = (torch.as_tensor(start[:, i]) for i in range(3))
        moved = torch.zeros(len(s), 2, dtype=torch.long)
        log_prob, kl, decided = torch.zeros(len(s)), torch.zeros(()), 0
        moves = torch.as_tensor(MOVES)
        for step in range(self.steps):
            action, step_log_prob, step_kl, n = self.decide(s, y, x, moved, self.steps - step, rng)
            log_prob, kl, decided = log_prob + step_log_prob, kl + step_kl, decided + n
            nx = (x + moves[action, 0]).clamp(0, cols - 1)
            ny = (y + moves[action, 1]).clamp(0, rows - 1)
            moved = torch.stack([nx - x, ny - y], 1)
            x, y = nx, ny
        return {"final": self.score[s, y, x], "log_prob": log_prob, "kl": kl / max(decided, 1)}


def save_memory(path, net, inputs, memory: Memory, state: dict, version, steps: int, margin: float):
    from training.net.checkpoint import save_checkpoint

    history = list(state.get("history", [])) + [{"rl": "memory"}]
    return save_checkpoint(path, {"kind": MEMORY_KIND, "args": net.args.to_dict(), "model": net.state_dict(),
                                  "feature_mean": inputs.feature_mean.tolist(), "feature_std": inputs.feature_std.tolist(),
                                  "dataset_version": version.info.version, "data": str(version.path), "history": history,
                                  "steps": steps, "last_margin": float(margin), "avoid_lost": False,
                                  "memory": memory.state_dict(), "memory_inputs": [memory.seen_width, memory.feature_width]})


class MemoryReplay:
    """The memory actor as a replay policy over a split's grids (training.offline.walks.walk's moves_at)."""

    def __init__(self, net, inputs, memory: Memory, data, steps: int, margin: float):
        self.walker = Walker(GridBatch(net, inputs, data, progress=False), Head(net), memory, margin, steps)

    @torch.no_grad()
    def moves_at(self, grids, s, y, x, last, rng, step, steps):
        action, *_ = self.walker.decide(torch.as_tensor(s), torch.as_tensor(y), torch.as_tensor(x), torch.as_tensor(last),
                                        steps - step, None)
        return MOVES[action.numpy()]


def run_memory(settings: MemorySettings) -> dict:
    """Train, select on held-out train scenes, replay on the val grids; writes <out>/memory.pt and memory.json."""
    from tqdm import tqdm

    from schemas.info import open_version
    from training.net.checkpoint import save_checkpoint
    from training.trial.fit import SplitData
    from training.trial.net import load_trial

    torch.set_num_threads(settings.threads)
    torch.manual_seed(settings.seed)
    clock = time.perf_counter()
    version = open_version(settings.data)
    net, inputs, state = load_trial(settings.checkpoint)
    check_actor(net, state, version, settings.checkpoint)
    train = SplitData(version, "train", net.args, settings.steps, settings.workers, not settings.no_progress)
    batch = GridBatch(net, inputs, train, progress=not settings.no_progress)
    scenes = len(train.grids.scene_ids)
    fit, held = held_out_rows(scenes, settings.holdout, settings.seed)
    out = Path(settings.out)
    out.mkdir(parents=True, exist_ok=True)
    pool = start_mask(train.grids, np.arange(scenes), settings.border)
    fit_starts = np.argwhere(pool & np.isin(np.arange(scenes), fit)[:, None, None])
    held_starts = np.argwhere(pool & np.isin(np.arange(scenes), held)[:, None, None])
    margin = float(state.get("last_margin", 0.0))
    memory = Memory(batch.seen.shape[1], batch.features.shape[1])
    walker = Walker(batch, Head(net), memory, margin, settings.steps, Head(frozen_copy(net)))
    params = list(net.head.parameters()) + list(memory.parameters())
    optimiser = torch.optim.Adam(params, lr=settings.lr)
    prepared = round(time.perf_counter() - clock, 1)

    def held_out_gain() -> float:
        with torch.no_grad():
            final = walker.walk(held_starts, None)["final"]
        return float(final.mean() - walker.score[tuple(torch.as_tensor(held_starts).T)].mean())

    saved = out / STATE_FILE
    resumed = resumed_state(saved, settings)
    if resumed:
        net.head.load_state_dict(resumed["head"])
        memory.load_state_dict(resumed["memory"])
        optimiser.load_state_dict(resumed["optimiser"])
        curve, done, best = resumed["curve"], resumed["update"], resumed["best"]
        print(f"resumed at update {done} from {saved}", flush=True)
    else:
        curve = [{"update": 0, "env_steps": 0, "held_out_gain": held_out_gain()}]
        best, done = {"update": 0, "gain": curve[0]["held_out_gain"], "state": _snapshot(net, memory)}, 0
        print(f"update 0 (the imitation net): held-out train gain {100 * curve[0]['held_out_gain']:+.2f}", flush=True)
    started = time.perf_counter()
    per_update = settings.starts * settings.group * settings.steps
    with tqdm(total=settings.updates, initial=done, desc="memory RL", unit="update", disable=settings.no_progress) as bar:
        for update in range(done + 1, settings.updates + 1):
            rng = np.random.default_rng([settings.seed, RL_ORDER, update])  # per update: a resumed run draws what it would have
            chosen = fit_starts[rng.integers(0, len(fit_starts), settings.starts)]
            sampler = torch.Generator().manual_seed(int(rng.integers(0, 2**63 - 1)))
            walks = walker.walk(np.repeat(chosen, settings.group, 0), sampler)
            final = walks["final"].view(settings.starts, settings.group).float()
            baseline = (final.sum(1, keepdim=True) - final) / (settings.group - 1)
            advantage = (final - baseline).reshape(-1)
            loss = -(advantage * walks["log_prob"]).mean() + settings.kl * walks["kl"]
            optimiser.zero_grad(set_to_none=True)
            loss.backward()
            optimiser.step()
            bar.update(1)
            if update % settings.eval_every == 0 or update == settings.updates:
                gain = held_out_gain()
                curve.append({"update": update, "env_steps": update * per_update, "held_out_gain": gain,
                              "sampled_final": float(final.mean()), "kl": float(walks["kl"].detach())})
                if gain > best["gain"]:
                    best = {"update": update, "gain": gain, "state": _snapshot(net, memory)}
                save_checkpoint(saved, {"settings": asdict(settings), "head": net.head.state_dict(), "memory": memory.state_dict(),
                                        "optimiser": optimiser.state_dict(), "curve": curve, "update": update, "best": best})
                tqdm.write(f"update {update}: held-out train gain {100 * gain:+.2f} (best {100 * best['gain']:+.2f} at {best['update']}), "
                           f"sampled final {float(final.mean()):.4f}, kl {float(walks['kl'].detach()):.3f}")
    trained = round(time.perf_counter() - started, 1)
    net.head.load_state_dict(best["state"]["head"])
    memory.load_state_dict(best["state"]["memory"])
    save_memory(out / "memory.pt", net, inputs, memory, state, version, settings.steps, margin)
    record = replay_record("memory", settings, version, net.args, lambda val: MemoryReplay(net, inputs, memory, val, settings.steps, margin),
                           best, curve, clock, "memory actor, policy gradient on the train grids", settings.workers,
                           prepare_seconds=prepared, train_seconds=trained, env_steps_per_update=per_update)
    saved.unlink(missing_ok=True)
    return record


def _snapshot(net, memory) -> dict:
    return {"head": state_copy(net.head), "memory": state_copy(memory)}
