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

from core.seeds import RL_ORDER
from training.rl.expected import expected_final, one_hot_moves
from training.rl.settings import FinetuneSettings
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

STATE_FILE = "finetune-state.pt"


def spread(values: torch.Tensor, where: np.ndarray, shape: tuple[int, ...], fill: float = 0.0) -> torch.Tensor:
    """(steps + 1, *shape, 9) from per-cell rows (steps + 1, N, 9) at the cells `where` (a tuple of index arrays)."""
    out = torch.full((values.shape[0], *shape, values.shape[-1]), fill, dtype=values.dtype)
    out[(slice(None), *[torch.as_tensor(w) for w in where])] = values
    return out


class Finetune:
    def __init__(self, settings: FinetuneSettings, net, inputs, state: dict, data):
        self.settings, self.net, self.state = settings, net, state
        self.margin = float(state.get("last_margin", 0.0))
        self.batch = GridBatch(net, inputs, data, progress=not settings.no_progress)
        self.fit, self.held = held_out_rows(len(data.grids.scene_ids), settings.holdout, settings.seed)
        self.border = settings.border
        self.head = Head(net)
        self.reference = Head(frozen_copy(net))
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


def run_finetune(settings: FinetuneSettings) -> dict:
    """Fine-tune, select on held-out train scenes, replay on the val grids; writes <out>/trial.pt and finetune.json."""
    from tqdm import tqdm

    from schemas.info import open_version
    from training.net.checkpoint import save_checkpoint
    from training.trial.fit import SplitData, policy_on
    from training.trial.net import load_trial, save_trial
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
    saved = out / STATE_FILE
    resumed = resumed_state(saved, settings)
    if resumed:
        net.head.load_state_dict(resumed["head"])
        job.optimiser.load_state_dict(resumed["optimiser"])
        curve, update, best = resumed["curve"], resumed["update"], resumed["best"]
        print(f"resumed at update {update} from {saved}", flush=True)
    else:
        curve, update = [{"update": 0, "env_steps": 0, "held_out_gain": job.held_out_gain(), "expected": None, "kl": 0.0}], 0
        best = {"update": 0, "gain": curve[0]["held_out_gain"], "head": state_copy(net.head)}
        print(f"update 0 (the imitation net): held-out train gain {100 * curve[0]['held_out_gain']:+.2f}", flush=True)
    per_update = int(start_mask(job.data_grids, job.fit, job.border).sum() * settings.steps / len(job.fit) * settings.scenes)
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
                    best = {"update": update, "gain": gain, "head": state_copy(net.head)}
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
    flown = TrialSettings(data=settings.data, out=settings.out, args=net.args, steps=settings.steps)
    record = replay_record("finetune", settings, version, net.args, lambda val: policy_on(net, inputs, val, flown, job.margin), best,
                           curve, clock, "fine-tune of the imitation net", settings.workers, prepare_seconds=prepared,
                           train_seconds=trained, env_steps_per_update=per_update)
    saved.unlink(missing_ok=True)
    return record
