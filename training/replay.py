"""Offline replay: fly policies over the recorded score grids of a version's val scenes, no rendering.

    python training/replay.py --data /tmp/policy-data/policy/latest
    python training/replay.py --data … --checkpoint runs/policy/best.pt --steps 10 --out runs/replay/policy
    python training/replay.py --data … --policies stay,grid-oracle,labels:ec,parallax

A walk starts at a cell; each step the policy picks a move per axis and the walker moves
one cell (a move off the grid is blocked: the walker stays on that axis). The step's
score is the recorded true-identity score, 0 where no face was detected. Walks start
from every interior cell (outside the label border) and from the 4 centre cells;
results are reported separately for starts with and without a detected face.

Policies, all vectorised over walks:
  stay, random, grid-oracle    (the best of the 9 recorded neighbours; stay wins ties)
  labels:<column>              the label column used as a perfect model (labels:all = every column)
  parallax                     the depth rule of training/parallax.py on the recorded depth crops
  model                        a checkpoint run once over the recorded face crops (needs --checkpoint)
Where a policy has no decision for a detected cell (labels outside the border) it stays;
where the face is lost it undoes its last move, as the live model policy does.
Writes <out>/replay.parquet (one row per policy, walk and step), summary.json, results.md.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

if __package__ in (None, ""):  # `python training/replay.py`: make the repo root importable
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402
import pyarrow as pa  # noqa: E402

from labelers.store import read_labels  # noqa: E402
from pipelines.grid import parse_key  # noqa: E402
from schemas.info import DatasetError, DatasetVersion, open_version  # noqa: E402
from schemas.tables import REPLAY, SCENES, SCORES, SchemaError, label_vectors, read_table, write_table  # noqa: E402

NO_DECISION = -128  # a cell where a table policy has nothing to say (int8)
MOVES = np.array([(dh, dv) for dv in (0, -1, 1) for dh in (0, -1, 1)])  # stay first: ties keep the walker still
START_SETS = ("interior", "center")


class ReplayError(ValueError):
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
    scenes = read_table(version.file("scenes.parquet"), SCENES)
    wanted = {s for s, sp in zip(scenes.column("scene_id").to_pylist(), scenes.column("split").to_pylist()) if sp == split}
    if not wanted:
        raise ReplayError(f"{version.path}: no {split!r} scenes to replay")
    files = version.scores_files(split)
    if not files:
        raise ReplayError(f"{version.path}: no scores/{split}-*.parquet; rebuild the version (make dataset)")
    table = pa.concat_tables([read_table(p, SCORES) for p in files])
    scene = table.column("scene_id").to_numpy()
    gx, gy = table.column("gx").to_numpy().astype(np.int64), table.column("gy").to_numpy().astype(np.int64)
    scene_ids, row = np.unique(scene, return_inverse=True)
    rows, cols = int(gy.max()) + 1, int(gx.max()) + 1
    if len(table) != len(scene_ids) * rows * cols:
        raise ReplayError(f"{version.path}: the {split} score tables do not hold full {rows}x{cols} grids; rebuild the version")
    detected = table.column("detected").to_numpy(zero_copy_only=False).astype(bool)
    out = {name: np.zeros((len(scene_ids), rows, cols), dtype) for name, dtype in
           (("score", np.float64), ("detected", bool), ("correct", bool), ("keys", object))}
    out["score"][row, gy, gx] = np.where(detected, np.nan_to_num(table.column("true_score").to_numpy(zero_copy_only=False)), 0.0)
    out["detected"][row, gy, gx] = detected
    out["correct"][row, gy, gx] = detected & table.column("correct").fill_null(False).to_numpy(zero_copy_only=False)
    out["keys"][row, gy, gx] = [k or "" for k in table.column("key").to_pylist()]
    if border is None:
        specs = [entry.get("spec", {}) for entry in version.info.labels.values()]
        border = max((int(s.get("border", 0)) for s in specs), default=0)
    return Grids(scene_ids, out["score"], out["detected"], out["correct"], out["keys"], border, split)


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


# ---- policies: decide(grids, scene, gy, gx, last (W, 2), rng) -> (W, 2) moves

class StayReplay:
    def decide(self, grids, s, y, x, last, rng):
        return np.zeros((len(s), 2), np.int64)


class RandomReplay:
    def decide(self, grids, s, y, x, last, rng):
        return rng.integers(-1, 2, (len(s), 2))


class GridOracle:
    """Privileged: the recorded neighbour (or the cell itself) with the best score."""

    def decide(self, grids, s, y, x, last, rng):
        n, rows, cols = grids.shape
        ny = np.clip(y[:, None] + MOVES[None, :, 1], 0, rows - 1)
        nx = np.clip(x[:, None] + MOVES[None, :, 0], 0, cols - 1)
        best = np.argmax(grids.score[s[:, None], ny, nx], axis=1)  # first maximum: stay wins ties
        return MOVES[best]


class TablePolicy:
    """Moves looked up per cell; no decision on a detected cell: stay; face lost: undo the last move."""

    def __init__(self, dh: np.ndarray, dv: np.ndarray):
        self.dh, self.dv = dh, dv

    def decide(self, grids, s, y, x, last, rng):
        move = np.stack([self.dh[s, y, x], self.dv[s, y, x]], 1).astype(np.int64)
        move[move == NO_DECISION] = 0
        lost = ~grids.detected[s, y, x]
        move[lost] = -last[lost]
        return move


def label_moves(version: DatasetVersion, grids: Grids, column: str) -> dict[str, tuple[int, int]]:
    """{key: (dh, dv)}: the move each labelled cell of the grids asks for (`policies.axis_moves`)."""
    from training.policies import axis_moves, none_threshold_of

    table, _ = read_labels(version)
    if table is None or column not in table.column_names:
        raise ReplayError(f"{version.path}: no label column {column!r}; make it with `make labels METHOD={column} DATA={version.path}`")
    threshold = none_threshold_of(version.info.labels.get(column, {}).get("spec", {}))
    h, valid = label_vectors(table.column(column), "h")
    v, _ = label_vectors(table.column(column), "v")
    keys = np.array(table.column("key").to_pylist(), dtype=object)
    mine = valid & np.isin(keys, grids.keys[grids.detected])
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


def crop_moves(version: DatasetVersion, grids: Grids, decide_batch, size: tuple[int, int] | None = None,
               workers: int = 0, progress: bool = True) -> dict:
    """{key: (dh, dv)} for every detected cell, from `decide_batch(images (B, 3, H, W), depth mm (B, H, W))`."""
    from tqdm import tqdm

    from training.data import SIZE, crop_batches, shard_index

    shards = shard_index([str(p) for p in version.shard_files(grids.split)])
    keys = grids.keys[grids.detected].tolist()
    missing = [k for k in keys if k not in shards]
    if missing:
        raise ReplayError(f"{len(missing)} detected cells (first {missing[0]}) have no sample in {version.path / 'shards'}; "
                          "rebuild the version")
    out: dict[str, tuple[int, int]] = {}
    with tqdm(total=len(keys), desc="recorded crops", unit="crop", disable=not progress) as bar:
        for names, images, depths in crop_batches(shards, keys, size or SIZE, workers=workers):
            dh, dv = decide_batch(images, depths)
            out.update(zip(names, zip(np.asarray(dh).tolist(), np.asarray(dv).tolist())))
            bar.update(len(names))
    return out


def parallax_policy(version: DatasetVersion, grids: Grids, workers: int = 0, progress: bool = True) -> TablePolicy:
    from training.parallax import ParallaxRule

    rule = ParallaxRule()
    moves = crop_moves(version, grids, lambda images, depths: rule.moves(depths.numpy()), workers=workers, progress=progress)
    return TablePolicy(*grids.table(moves))


def model_moves(version: DatasetVersion, grids: Grids, policy, workers: int = 0, progress: bool = True) -> dict:
    """{key: (dh, dv)} of a ModelPolicy (or anything with .moves(images) and .input_size) on every detected cell."""
    return crop_moves(version, grids, lambda images, depths: policy.moves(images), policy.input_size, workers, progress)


def model_policy(version: DatasetVersion, grids: Grids, checkpoint: str, workers: int = 0, progress: bool = True) -> TablePolicy:
    import torch

    from training.policies import ModelPolicy, none_threshold_of

    column = torch.load(checkpoint, map_location="cpu", weights_only=False)["label_column"]
    threshold = none_threshold_of(version.info.labels.get(column, {}).get("spec", {}))
    policy = ModelPolicy(checkpoint, soft=threshold > 0, none_threshold=threshold)
    return TablePolicy(*grids.table(model_moves(version, grids, policy, workers, progress)))


def detected_gain(grids: Grids, policy, steps: int = 10) -> float:
    """Mean final score over stay's, from every detected interior start: the number model selection uses."""
    start = starts(grids, "interior")
    start = start[grids.detected[start[:, 0], start[:, 1], start[:, 2]]]
    final = walk(grids, start, policy, steps)["score"][:, -1]
    return float(final.mean() - grids.score[start[:, 0], start[:, 1], start[:, 2]].mean())


class ReplaySelection:
    """Replay on the recorded val grids, for model selection: the model's gain over `stay` from
    every detected interior start, and that gain as a fraction of its label column's."""

    def __init__(self, version, column: str, steps: int, workers: int):
        self.version, self.steps, self.workers = version, steps, workers
        self.grids = load_grids(version, "val")
        self.label_gain = detected_gain(self.grids, label_policy(version, self.grids, column), steps)

    def __call__(self, model, device, input_size, none_threshold: float) -> dict:
        from training.policies import ModelPolicy

        policy = ModelPolicy.wrap(model, input_size, none_threshold, device)
        moves = model_moves(self.version, self.grids, policy, self.workers, progress=False)
        gain = detected_gain(self.grids, TablePolicy(*self.grids.table(moves)), self.steps)
        return {"replay_gain": gain, "replay_label_gain": self.label_gain,
                "replay_fraction": gain / self.label_gain if self.label_gain > 0 else 0.0}


# ---- walking

def walk(grids: Grids, start: np.ndarray, policy, steps: int, seed: int = 0) -> dict[str, np.ndarray]:
    """Walk every start for `steps` moves; (W, steps + 1) arrays of gx, gy, score, detected, correct."""
    rng = np.random.default_rng(seed)
    n, rows, cols = grids.shape
    s, y, x = start[:, 0].copy(), start[:, 1].copy(), start[:, 2].copy()
    last = np.zeros((len(s), 2), np.int64)
    out = {k: np.zeros((len(s), steps + 1), dtype) for k, dtype in
           (("gx", np.int16), ("gy", np.int16), ("score", np.float64), ("detected", bool), ("correct", bool))}
    for step in range(steps + 1):
        out["gx"][:, step], out["gy"][:, step] = x, y
        out["score"][:, step], out["detected"][:, step], out["correct"][:, step] = grids.score[s, y, x], grids.detected[s, y, x], grids.correct[s, y, x]
        if step == steps:
            break
        move = np.asarray(policy.decide(grids, s, y, x, last, rng), dtype=np.int64)
        nx, ny = np.clip(x + move[:, 0], 0, cols - 1), np.clip(y + move[:, 1], 0, rows - 1)
        last = np.stack([nx - x, ny - y], 1)  # the move made: a blocked axis counts as no move
        x, y = nx, ny
    return out


# ---- summaries

def _stats(walks: dict[str, np.ndarray], mask: np.ndarray) -> dict:
    if not mask.any():
        return {"walks": 0}
    score = walks["score"][mask]
    return {"walks": int(mask.sum()), "start_score": float(score[:, 0].mean()), "final_score": float(score[:, -1].mean()),
            "final_score_std": float(score[:, -1].std()), "score_per_step": [round(float(v), 6) for v in score.mean(0)],
            "final_face_lost": float(1 - walks["detected"][mask][:, -1].mean()),
            "final_rank1": float(walks["correct"][mask][:, -1].mean())}


def summarise(results: dict[str, dict[str, dict]], start_detected: dict[str, np.ndarray]) -> dict:
    """Per start set and start group (all / detected / undetected): each policy's stats, its gain over
    stay and the fraction of the grid-oracle's gain it reaches."""
    summary = {}
    for which, by_policy in results.items():
        groups = {"all": np.ones_like(start_detected[which]), "detected": start_detected[which], "undetected": ~start_detected[which]}
        summary[which] = {}
        for group, mask in groups.items():
            stats = {name: _stats(walks, mask) for name, walks in by_policy.items()}
            stay = stats.get("stay", {}).get("final_score")
            oracle = stats.get("grid-oracle", {}).get("final_score")
            for s in stats.values():
                if s["walks"] and stay is not None:
                    s["gain_over_stay"] = s["final_score"] - stay
                    if oracle is not None and oracle - stay > 0:
                        s["fraction_of_oracle_gain"] = s["gain_over_stay"] / (oracle - stay)
            summary[which][group] = stats
    return summary


def results_markdown(summary: dict, meta: dict) -> str:
    lines = [f"# Replay on recorded grids: {meta['dataset']} ({meta['split']} scenes)", "",
             f"{meta['scenes']} scenes, {meta['steps']} steps per walk; score = recorded true-identity score exp(-d), "
             "0 where no face was detected. Gain is over `stay`; the fraction is of the grid oracle's gain.", ""]
    for which in summary:
        for group in ("all", "detected", "undetected"):
            stats = summary[which][group]
            if not next(iter(stats.values()))["walks"]:
                continue
            lines += [f"## {which} starts, {group} ({next(iter(stats.values()))['walks']} walks)", "",
                      "| policy | start score (%) | final score (%) | gain over stay (pts) | fraction of oracle gain | face lost (final) | rank-1 (final) |",
                      "|---|---|---|---|---|---|---|"]
            for name, s in stats.items():
                frac = s.get("fraction_of_oracle_gain")
                lines.append(f"| {name} | {100 * s['start_score']:.2f} | {100 * s['final_score']:.2f} ± {100 * s['final_score_std']:.2f} | "
                             f"{100 * s.get('gain_over_stay', 0):+.2f} | {'-' if frac is None else f'{frac:.2f}'} | "
                             f"{100 * s['final_face_lost']:.1f} % | {100 * s['final_rank1']:.1f} % |")
            lines.append("")
    if meta.get("agreement"):
        lines += ["## Agreement with the label columns (labelled val cells whose label moves on that axis)", "",
                  "| policy | " + " | ".join(f"{c} h / v" for c in next(iter(meta["agreement"].values()))) + " |",
                  "|---|" + "---|" * len(next(iter(meta["agreement"].values())))]
        for name, by_column in meta["agreement"].items():
            cells = [" / ".join("-" if a[axis] is None else f"{a[axis]:.3f}" for axis in ("h", "v")) for a in by_column.values()]
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines) + "\n"


def replay_table(results: dict[str, dict[str, dict]], grids: Grids, start_cells: dict[str, np.ndarray]) -> pa.Table:
    columns: dict[str, list] = {c.name: [] for c in REPLAY.columns}
    for which, by_policy in results.items():
        start = start_cells[which]
        for name, walks in by_policy.items():
            w, steps = walks["score"].shape
            columns["policy"].append(np.full(w * steps, name, object))
            columns["start_set"].append(np.full(w * steps, which, object))
            columns["walk"].append(np.repeat(np.arange(w), steps))
            columns["scene_id"].append(np.repeat(grids.scene_ids[start[:, 0]], steps))
            columns["start_gx"].append(np.repeat(start[:, 2], steps))
            columns["start_gy"].append(np.repeat(start[:, 1], steps))
            columns["step"].append(np.tile(np.arange(steps), w))
            for k in ("gx", "gy", "detected", "correct"):
                columns[k].append(walks[k].ravel())
            columns["true_score"].append(walks["score"].ravel())
    arrays = [pa.array(np.concatenate(columns[c.name]), type=c.type) for c in REPLAY.columns]
    return pa.Table.from_arrays(arrays, schema=REPLAY.schema)


def build_policies(names: list[str], version: DatasetVersion, grids: Grids, checkpoint: str | None, workers: int = 0,
                   progress: bool = True) -> dict:
    label_columns = [n for n in version.info.labels]
    expanded = []
    for name in names:
        expanded += [f"labels:{c}" for c in label_columns] if name == "labels:all" else [name]
    policies = {}
    for name in expanded:
        if name == "stay":
            policies[name] = StayReplay()
        elif name == "random":
            policies[name] = RandomReplay()
        elif name == "grid-oracle":
            policies[name] = GridOracle()
        elif name.startswith("labels:"):
            policies[name] = label_policy(version, grids, name.split(":", 1)[1])
        elif name == "parallax":
            policies[name] = parallax_policy(version, grids, workers, progress)
        elif name == "model":
            if not checkpoint:
                raise ReplayError("the 'model' policy needs --checkpoint (or leave it out of --policies)")
            policies[name] = model_policy(version, grids, checkpoint, workers, progress)
        else:
            raise ReplayError(f"unknown replay policy {name!r}; choose from stay, random, grid-oracle, labels:<column>, "
                              f"labels:all, parallax, model (label columns here: {label_columns})")
    if "stay" not in policies:
        policies = {"stay": StayReplay(), **policies}  # gains are measured against it
    return policies


def replay(version: DatasetVersion, names: list[str], steps: int = 10, checkpoint: str | None = None, split: str = "val",
           seed: int = 0, workers: int = 0, progress: bool = True) -> tuple[dict, pa.Table, dict]:
    """(summary, replay table, meta) of every policy from every start set."""
    grids = load_grids(version, split)
    policies = build_policies(names, version, grids, checkpoint, workers, progress)
    start_cells = {which: starts(grids, which) for which in START_SETS}
    results = {which: {name: walk(grids, start, policy, steps, seed) for name, policy in policies.items()}
               for which, start in start_cells.items()}
    start_detected = {which: grids.detected[c[:, 0], c[:, 1], c[:, 2]] for which, c in start_cells.items()}
    meta = {"dataset": version.info.version, "data": str(version.path), "split": split, "scenes": int(len(grids.scene_ids)),
            "steps": steps, "seed": seed, "checkpoint": checkpoint, "border": grids.border}
    columns = {c: label_moves(version, grids, c) for c in version.info.labels}
    meta["agreement"] = {name: {c: agreement(p, grids, moves) for c, moves in columns.items()}
                         for name, p in policies.items() if name in ("parallax", "model")}
    return summarise(results, start_detected), replay_table(results, grids, start_cells), meta


def get_args_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", help="dataset version (default: the checkpoint's)")
    p.add_argument("--checkpoint", help="a train.py checkpoint for the 'model' policy")
    p.add_argument("--policies", default=None,
                   help="comma list (default: stay,random,grid-oracle,labels:all,parallax, and model with --checkpoint)")
    p.add_argument("--steps", type=int, default=10, help="moves per walk (default: %(default)s)")
    p.add_argument("--split", default="val", help="scenes to replay (default: %(default)s)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random policy (default: %(default)s)")
    p.add_argument("--workers", type=int, default=1, help="processes decoding the recorded crops (default: %(default)s)")
    p.add_argument("--out", default=None, help="output folder (default: runs/replay/<checkpoint run or baselines>)")
    p.add_argument("--no-progress", action="store_true")
    return p


def main(args: argparse.Namespace) -> int:
    if args.steps < 1 or not 0 <= args.workers <= 64:
        raise ReplayError("--steps must be >= 1 and --workers between 0 and 64")
    if args.checkpoint and not Path(args.checkpoint).is_file():
        raise ReplayError(f"{args.checkpoint}: no checkpoint there; train one with `python training/train.py` or fix the path")
    data = args.data
    if data is None and args.checkpoint:
        import torch

        data = torch.load(args.checkpoint, map_location="cpu", weights_only=False)["config"]["data"]
    if data is None:
        raise ReplayError("pass --data <version dir> (or --checkpoint, whose dataset is used)")
    version = open_version(data)
    names = args.policies.split(",") if args.policies else ["stay", "random", "grid-oracle", "labels:all", "parallax"] + (["model"] if args.checkpoint else [])
    names = [n.strip() for n in names if n.strip()]
    start = time.perf_counter()
    summary, table, meta = replay(version, names, args.steps, args.checkpoint, args.split, args.seed, args.workers,
                                  not args.no_progress)
    meta["seconds"] = round(time.perf_counter() - start, 2)
    out = Path(args.out or f"runs/replay/{Path(args.checkpoint).parent.name if args.checkpoint else 'baselines'}")
    out.mkdir(parents=True, exist_ok=True)
    write_table(table, out / "replay.parquet", REPLAY)
    (out / "summary.json").write_text(json.dumps({**meta, "results": summary}, indent=2) + "\n")
    (out / "results.md").write_text(results_markdown(summary, meta))
    print((out / "results.md").read_text())
    print(f"wrote {out} in {meta['seconds']} s")
    return 0


def cli(argv: list[str] | None = None) -> int:
    from training.data import DataError

    try:
        return main(get_args_parser().parse_args(argv))
    except (ReplayError, DatasetError, SchemaError, DataError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(cli())
