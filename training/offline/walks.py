"""Walks over recorded score grids: the grids of a split, start cells, table policies, the vectorised walk.

    from training.offline.walks import load_grids, starts, walk, GridOracle, label_policy
    grids = load_grids(version, "val")                    # (scenes, rows, cols) score / detected / correct / keys
    start = starts(grids, "interior")                     # (W, 3) scene, gy, gx
    out = walk(grids, start, GridOracle(), steps=10)      # (W, 11) arrays of gx, gy, score, detected, correct

A move off the grid is blocked on that axis (and the blocked move is what "undo"
remembers); a table policy with no decision for a cell stays; where the face is lost
it undoes its last move, as the live model policy does. RememberingPolicy also keeps,
per walk, the cells where it saw no face and never moves back onto one.
"""


from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyarrow as pa

from core.errors import UserError
from labelers.plan import MOVES, STAY, optimal_moves, reachable
from labelers.store import read_labels
from schemas.info import DatasetVersion
from schemas.samples import parse_key
from schemas.tables import SCORES, cell_grids, label_vectors, read_table, scene_splits

NO_DECISION = -128  # a cell where a table policy has nothing to say (int8)
START_SETS = ("interior", "center")


class ReplayError(UserError, ValueError):
    """The replay request cannot be served (the message says why and the fix)."""


@dataclass(frozen=True)
class Grids:
    """Recorded cells of a split's scenes as dense (scenes, rows, cols) arrays."""

    scene_ids: np.ndarray  # (S,)
    score: np.ndarray  # true-identity score, 0 where no face was detected
    detected: np.ndarray  # bool
    correct: np.ndarray  # bool, rank-1 right (False where not detected)
    keys: np.ndarray  # object: WebDataset sample key, "" where not detected
    border: int  # label border: interior cells are at least this far from every edge
    split: str
    nearest: np.ndarray | None = None  # score to the nearest gallery embedding (the live evaluator's final score), 0 where undetected

    @property
    def shape(self) -> tuple[int, int, int]:
        return self.score.shape

    def cell_index(self, keys: list[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(scene row, gy, gx) arrays of sample keys."""
        row_of = {int(s): i for i, s in enumerate(self.scene_ids)}
        parsed = np.array([parse_key(k) for k in keys], dtype=np.int64).reshape(-1, 3)
        return np.array([row_of[s] for s in parsed[:, 0]], dtype=np.int64), parsed[:, 1], parsed[:, 2]

    def table(self, cells: dict[str, tuple[int, int]]) -> tuple[np.ndarray, np.ndarray]:
        """Per-cell decision arrays (S, rows, cols) int8 from {key: (dh, dv)}; NO_DECISION elsewhere."""
        dh = np.full(self.shape, NO_DECISION, np.int8)
        dv = np.full(self.shape, NO_DECISION, np.int8)
        if cells:
            s, y, x = self.cell_index(list(cells))
            moves = np.array(list(cells.values()), dtype=np.int8).reshape(-1, 2)
            dh[s, y, x], dv[s, y, x] = moves[:, 0], moves[:, 1]
        return dh, dv


def load_grids(version: DatasetVersion, split: str = "val", border: int | None = None) -> Grids:
    wanted = {s for s, sp in scene_splits(version).items() if sp == split}
    if not wanted:
        raise ReplayError(f"{version.path}: no {split!r} scenes to replay")
    files = version.scores_files(split)
    if not files:
        raise ReplayError(f"{version.path}: no scores/{split}-*.parquet; rebuild the version (make dataset)")
    table = pa.concat_tables([read_table(p, SCORES) for p in files])
    detected = table.column("detected").to_numpy(zero_copy_only=False).astype(bool)
    scene_ids, out = cell_grids(table, {
        "score": np.where(detected, np.nan_to_num(table.column("true_score").to_numpy(zero_copy_only=False)), 0.0),
        "detected": detected,
        "correct": detected & table.column("correct").fill_null(False).to_numpy(zero_copy_only=False),
        "keys": np.array([k or "" for k in table.column("key").to_pylist()], dtype=object),
        "nearest": np.where(detected, np.nan_to_num(table.column("score").to_numpy(zero_copy_only=False)), 0.0),
    }, ReplayError, f"{version.path}: the {split} score tables")
    if border is None:
        specs = [version.info.label_spec(column) for column in version.info.labels]
        border = max((int(s.get("border", 0)) for s in specs), default=0)
    return Grids(scene_ids, out["score"], out["detected"], out["correct"], out["keys"], border, split, out["nearest"])


def starts(grids: Grids, which: str) -> np.ndarray:
    """(W, 3) start cells (scene row, gy, gx): every interior cell, or the 4 centre cells, of every scene."""
    n, rows, cols = grids.shape
    if which == "interior":
        b = grids.border
        ys, xs = np.meshgrid(np.arange(b, rows - b), np.arange(b, cols - b), indexing="ij")
    elif which == "center":
        ys, xs = np.meshgrid([(rows - 1) // 2, rows // 2], [(cols - 1) // 2, cols // 2], indexing="ij")
    else:
        raise ReplayError(f"unknown start set {which!r}; choose from {START_SETS}")
    cells = np.unique(np.stack([ys.ravel(), xs.ravel()], 1), axis=0)
    scene = np.repeat(np.arange(n), len(cells))
    return np.column_stack([scene, np.tile(cells, (n, 1))]).astype(np.int64)


# ---- replay policies: moves_for(grids, scene, gy, gx, last (W, 2), rng) -> (W, 2) moves, one row per walk
# (vectorised over walks; the live policies of training.live.policies decide(context) one view at a time).
# A policy that needs the step (a plan, or a first view without a previous one) has
# moves_at(grids, scene, gy, gx, last, rng, step, steps) instead.

class StayReplay:
    def moves_for(self, grids, s, y, x, last, rng):
        return np.zeros((len(s), 2), np.int64)


class RandomReplay:
    def moves_for(self, grids, s, y, x, last, rng):
        return rng.integers(-1, 2, (len(s), 2))


class GridOracle:
    """Privileged: the recorded neighbour (or the cell itself) with the best score."""

    def moves_for(self, grids, s, y, x, last, rng):
        n, rows, cols = grids.shape
        ny = np.clip(y[:, None] + MOVES[None, :, 1], 0, rows - 1)
        nx = np.clip(x[:, None] + MOVES[None, :, 0], 0, cols - 1)
        best = np.argmax(grids.score[s[:, None], ny, nx], axis=1)  # first maximum: stay wins ties
        return MOVES[best]


class GridOptimal:
    """Privileged and exact: the first move of the best walk over the recorded grid for the moves left
    (dynamic programming, labelers.plan), so every walk ends at the best score its start can reach."""

    def __init__(self):
        self._values: tuple[int, int, np.ndarray] | None = None

    def moves_at(self, grids, s, y, x, last, rng, step, steps):
        if self._values is None or self._values[:2] != (id(grids), steps):
            self._values = (id(grids), steps, reachable(grids.score, steps))
        return optimal_moves(self._values[2], s, y, x, steps - step)


def optimum(grids: Grids, start: np.ndarray, steps: int) -> np.ndarray:
    """(W,) the best final score any walk of `steps` moves from each start can reach."""
    return reachable(grids.score, steps)[steps][start[:, 0], start[:, 1], start[:, 2]]


class TablePolicy:
    """Moves looked up per cell. No decision on a detected cell: stay. Face lost: the cell's decision when
    the table has one (a policy that acts on undetected views), else undo the last move."""

    def __init__(self, dh: np.ndarray, dv: np.ndarray):
        self.dh, self.dv = dh, dv

    def moves_for(self, grids, s, y, x, last, rng):
        move = np.stack([self.dh[s, y, x], self.dv[s, y, x]], 1).astype(np.int64)
        undecided = move[:, 0] == NO_DECISION
        move[undecided] = 0
        undo = undecided & ~grids.detected[s, y, x]
        move[undo] = -last[undo]
        return move


class RememberingPolicy:
    """Moves ranked per cell, best first; each walk remembers the cells where it saw no face and takes its best move
    that does not go back onto one (the drone's own memory, by its odometry: no other cell's score is read). Without it
    a deterministic policy that moves onto a lost face, undoes the move and decides the same again circles for the rest
    of the walk. A move below the first explores, and only a later move can undo it: on the last move the walk takes
    its first move or, where that one is remembered lost, stays. As TablePolicy elsewhere: no decision on a detected
    cell: stay; face lost without one: undo.

    `ranked`: (L, S, rows, cols, 9) int8 indices into MOVES, -1 where there is no decision; table k serves the steps
    with k moves to go (a net that reads `left`), the last one every step with more (L = 1: one table for all)."""

    def __init__(self, ranked: np.ndarray):
        self.ranked = ranked
        self.lost: np.ndarray | None = None  # (W, rows, cols): the cells each walk has seen without a face

    def moves_at(self, grids, s, y, x, last, rng, step, steps):
        _, rows, cols = grids.shape
        if step == 0:
            self.lost = np.zeros((len(s), rows, cols), bool)
        w = np.arange(len(s))
        self.lost[w, y, x] |= ~grids.detected[s, y, x]
        ranked = self.ranked[min(steps - step, len(self.ranked) - 1), s, y, x].astype(np.int64)  # (W, 9)
        candidates = MOVES[np.maximum(ranked, 0)]  # (W, 9, 2)
        ty = np.clip(y[:, None] + candidates[..., 1], 0, rows - 1)
        tx = np.clip(x[:, None] + candidates[..., 0], 0, cols - 1)
        free = ~self.lost[w[:, None], ty, tx]
        if steps - step == 1:  # the last move: the first one, else stay (an exploring move could not be undone)
            free &= (np.arange(9) == 0)[None] | (ranked == STAY)
        move = candidates[w, np.where(free.any(1), free.argmax(1), 0)]  # every move seen lost: the best one anyway
        undecided = ranked[:, 0] < 0
        move[undecided] = 0
        undo = undecided & ~grids.detected[s, y, x]
        move[undo] = -last[undo]
        return move


def label_moves(version: DatasetVersion, grids: Grids, column: str) -> dict[str, tuple[int, int]]:
    """{key: (dh, dv)}: the move each labelled cell of the grids asks for (`policies.axis_moves`)."""
    from training.policies.moves import axis_moves, none_threshold_of

    table, _ = read_labels(version)
    if table is None or column not in table.column_names:
        raise ReplayError(f"{version.path}: no label column {column!r}; make it with `make labels METHOD={column} DATA={version.path}`")
    threshold = none_threshold_of(version.info.label_spec(column))
    h, valid = label_vectors(table.column(column), "h")
    v, _ = label_vectors(table.column(column), "v")
    keys = np.array(table.column("key").to_pylist(), dtype=object)
    mine = valid & np.isin(keys, grids.keys[grids.keys != ""])  # undetected cells too, where the column labels them
    dh, dv = axis_moves(h[mine], threshold), axis_moves(v[mine], threshold)
    return dict(zip(keys[mine].tolist(), zip(dh.tolist(), dv.tolist())))


def label_policy(version: DatasetVersion, grids: Grids, column: str) -> TablePolicy:
    """The label column itself as the policy: an upper bound for a network trained on it."""
    return TablePolicy(*grids.table(label_moves(version, grids, column)))


def agreement(policy: TablePolicy, grids: Grids, labels: dict[str, tuple[int, int]]) -> dict:
    """How often a table policy's move equals the label's, per axis, on labelled cells whose label moves."""
    keys = list(labels)
    s, y, x = grids.cell_index(keys)
    wanted = np.array(list(labels.values()), dtype=np.int64).reshape(-1, 2)
    out = {}
    for axis, table in ((0, policy.dh), (1, policy.dv)):
        acting = wanted[:, axis] != 0
        got = table[s, y, x].astype(np.int64)
        out["hv"[axis]] = float((got[acting] == wanted[acting, axis]).mean()) if acting.any() else None
        out[f"cells_{'hv'[axis]}"] = int(acting.sum())
    return out


def detected_gain(grids: Grids, policy, steps: int = 10) -> float:
    """Mean final score over stay's, from every detected interior start: the number model selection uses."""
    start = starts(grids, "interior")
    start = start[grids.detected[start[:, 0], start[:, 1], start[:, 2]]]
    final = walk(grids, start, policy, steps)["score"][:, -1]
    return float(final.mean() - grids.score[start[:, 0], start[:, 1], start[:, 2]].mean())


# ---- walking

def walk(grids: Grids, start: np.ndarray, policy, steps: int, seed: int = 0) -> dict[str, np.ndarray]:
    """Walk every start for `steps` moves; (W, steps + 1) arrays of gx, gy, score (the true identity's), detected,
    correct, and nearest (the nearest gallery embedding's score, what live episodes report) where the grids have it."""
    rng = np.random.default_rng(seed)
    n, rows, cols = grids.shape
    s, y, x = start[:, 0].copy(), start[:, 1].copy(), start[:, 2].copy()
    last = np.zeros((len(s), 2), np.int64)
    out = {k: np.zeros((len(s), steps + 1), dtype) for k, dtype in
           (("gx", np.int16), ("gy", np.int16), ("score", np.float64), ("detected", bool), ("correct", bool))}
    if grids.nearest is not None:
        out["nearest"] = np.zeros((len(s), steps + 1), np.float64)
    for step in range(steps + 1):
        out["gx"][:, step], out["gy"][:, step] = x, y
        out["score"][:, step], out["detected"][:, step], out["correct"][:, step] = grids.score[s, y, x], grids.detected[s, y, x], grids.correct[s, y, x]
        if grids.nearest is not None:
            out["nearest"][:, step] = grids.nearest[s, y, x]
        if step == steps:
            break
        planned = getattr(policy, "moves_at", None)
        move = planned(grids, s, y, x, last, rng, step, steps) if planned else policy.moves_for(grids, s, y, x, last, rng)
        move = np.asarray(move, dtype=np.int64)
        nx, ny = np.clip(x + move[:, 0], 0, cols - 1), np.clip(y + move[:, 1], 0, rows - 1)
        last = np.stack([nx - x, ny - y], 1)  # the move made: a blocked axis counts as no move
        x, y = nx, ny
    return out
