"""A trial's replay bench: the val grids' baselines walked once, then each net's decisions scored against them.

    bench = ReplayBench(val, steps=10)       # val: training.trial.fit.SplitData
    row = bench.score(net_policy(val, net, outputs))   # outputs: training.trial.fit.outputs_on(net, inputs, val, 10)
    bench.baselines                          # the same numbers for stay, parallax, the oracles, a perfect follower

Walks as in training/replay.py (the same `walk`, starts and paired bootstrap over scenes): from
every detected interior cell (at least REPLAY_BORDER cells from every edge, whatever labels the
version holds), from the detected centre cells, and (for a net that acts where the face is lost)
from every interior cell. Scores are the true identity's (what the DP plans for); under `nearest`,
the same walks are scored as live episodes report them, by the nearest gallery embedding.
`follower` is the exact plan's first move as a table: what a net that learned its `move` target
perfectly would do.
"""

from __future__ import annotations

import numpy as np

from labelers.plan import MOVES
from training.offline.report import summarise
from training.offline.walks import NO_DECISION, GridOptimal, GridOracle, RememberingPolicy, StayReplay, TablePolicy, optimum, starts, walk
from training.trial.net import TrialNet, moves_of, ranks_of

REPLAY_BORDER = 3  # interior starts as activeface-replay has them on a version with the thesis label columns (border 3)
GROUPS = (("interior", "detected"), ("center", "detected"), ("interior", "all"))
SHOWN = ("final_score", "gain_over_stay", "fraction_of_oracle_gain", "regret_optimum", "final_face_lost")


class LeftTablePolicy:
    """One table per number of moves to go (a net that reads `left`): step `step` of `steps` looks up table steps - step."""

    def __init__(self, tables: list[TablePolicy]):
        self.tables = tables

    def moves_at(self, grids, s, y, x, last, rng, step, steps):
        return self.tables[min(steps - step, len(self.tables) - 1)].moves_for(grids, s, y, x, last, rng)


def table_policy(data, moves: np.ndarray, where: np.ndarray) -> TablePolicy | LeftTablePolicy:
    """A replay table policy of per-sample moves (N, 2) of a split's cached samples, deciding where `where` (N,) holds;
    moves (steps + 1, N, 2) of a net that reads `left`: one table per number of moves to go."""
    if moves.ndim == 3:
        return LeftTablePolicy([table_policy(data, m, where) for m in moves])
    dh = np.full(data.grids.shape, NO_DECISION, np.int8)
    dv = dh.copy()
    dh[data.s[where], data.y[where], data.x[where]] = moves[where, 0]
    dv[data.s[where], data.y[where], data.x[where]] = moves[where, 1]
    return TablePolicy(dh, dv)


def net_policy(data, net: TrialNet, outputs: np.ndarray, last_margin: float = 0.0, avoid_lost: bool = False):
    """The replay policy of a net's raw outputs on a split's cached samples (training.trial.fit.outputs_on): its moves as
    tables (training.trial.net.moves_of), or with `avoid_lost` its moves ranked, walked with a memory of the cells where
    the face was lost (training.offline.walks.RememberingPolicy), as live episodes fly it."""
    if not avoid_lost:
        return table_policy(data, moves_of(net, outputs, last_margin), data.acting)
    ranks = ranks_of(net, outputs, last_margin)
    ranked = np.full((len(ranks), *data.grids.shape, 9), -1, np.int8)
    where = data.acting
    ranked[:, data.s[where], data.y[where], data.x[where]] = ranks[:, where]
    return RememberingPolicy(ranked)


class ReplayBench:
    def __init__(self, val, steps: int):
        self.val, self.steps = val, steps
        grids = val.grids
        self.cells = {which: starts(grids, which) for which in ("interior", "center")}
        self.detected = {w: grids.detected[c[:, 0], c[:, 1], c[:, 2]] for w, c in self.cells.items()}
        self.optima = {w: optimum(grids, c, steps) for w, c in self.cells.items()}
        self.scenes = {w: grids.scene_ids[c[:, 0]] for w, c in self.cells.items()}
        detected = val.detected
        parallax = np.where(detected[:, None], val.cache.parallax, NO_DECISION)
        follower = MOVES[val.best]
        self.policies = {"stay": StayReplay(), "parallax": table_policy(val, parallax, detected), "grid-oracle": GridOracle(),
                         "grid-optimal": GridOptimal(), "follower": table_policy(val, follower, val.acting)}
        self.walks = {w: {name: walk(grids, c, p, steps) for name, p in self.policies.items()} for w, c in self.cells.items()}
        self.baselines = self._summary(None)

    def _summary(self, model_walks: dict | None) -> dict:
        results = {w: {**by, **({"model": model_walks[w]} if model_walks else {})} for w, by in self.walks.items()}
        out = self._groups(summarise(results, self.detected, self.optima, self.scenes))
        if self.val.grids.nearest is not None:  # the same walks scored as live episodes are: the nearest gallery embedding's score
            nearest = {w: {name: {**walks, "score": walks["nearest"]} for name, walks in by.items()} for w, by in results.items()}
            out["nearest"] = self._groups(summarise(nearest, self.detected, self.optima, self.scenes))
        return out

    def _groups(self, summary: dict) -> dict:
        out = {}
        for which, group in GROUPS:
            stats = summary[which][group]
            out[f"{which}_{group}"] = {name: {**{k: s[k] for k in SHOWN if k in s},
                                              "paired": {ref: {k: d[k] for k in ("mean", "low", "high")}
                                                         for ref, d in s.get("paired", {}).items()}}
                                       for name, s in stats.items() if s["walks"]}
            out[f"{which}_{group}"]["walks"] = int(next(iter(stats.values()))["walks"])
        return out

    def score(self, policy) -> dict:
        """The model's replay numbers (and every baseline's, paired with it) for a replay policy over the val grids
        (`net_policy` of the net's outputs on every cached val sample)."""
        model = {w: walk(self.val.grids, c, policy, self.steps) for w, c in self.cells.items()}
        summary = self._summary(model)
        out = {group: stats["model"] | {"walks": stats["walks"]} for group, stats in summary.items() if group != "nearest"}
        if "nearest" in summary:
            out["nearest"] = {group: stats["model"] for group, stats in summary["nearest"].items()}
        return out

    def line(self, iteration: int, row: dict) -> str:
        d = row["interior_detected"]
        c = row["center_detected"]
        base = self.baselines["interior_detected"]

        def ci(p: dict) -> str:
            return f"{100 * p['mean']:+.2f} [{100 * p['low']:+.2f}, {100 * p['high']:+.2f}]"

        return (f"iteration {iteration}: replay, detected interior starts: gain over stay {100 * d['gain_over_stay']:+.2f} "
                f"(grid oracle {100 * base['grid-oracle']['gain_over_stay']:+.2f}, parallax {100 * base['parallax']['gain_over_stay']:+.2f}); "
                f"- parallax {ci(d['paired']['parallax'])}, - grid oracle {ci(d['paired']['oracle'])}; "
                f"centre starts - parallax {ci(c['paired']['parallax'])}")
