"""Train a HydraNet direction policy on a dataset version.

    python training/train.py --labels ec
    python training/train.py --labels ds --backbone resnet18 --no-depth --epochs 5 --data data/default/latest
    python training/train.py --labels ec --name my-run --resume        # continue runs/my-run/last.pt exactly

Reads top to bottom: parse args -> build data -> build model -> loop -> checkpoint.
Writes runs/<name>/: best.pt, last.pt, metrics.jsonl, curves.png, confusion.png, config.json.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

if __package__ in (None, ""):  # `python training/train.py`: make the repo root importable
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import torch  # noqa: E402
from tqdm import tqdm  # noqa: E402

from schemas.info import DatasetError, open_version  # noqa: E402
from schemas.tables import SchemaError  # noqa: E402
from training.checkpoint import CheckpointError, check_compatible, load_checkpoint, save_checkpoint  # noqa: E402
from training.data import SIZE, DataError, DataSpec, batches, label_index  # noqa: E402
from training.model import BACKBONES, HydraNet, ModelArgs, PretrainedUnavailable, hydra_loss  # noqa: E402
from training.policies import axis_moves, none_threshold_of  # noqa: E402
from training.replay import ReplaySelection  # noqa: E402
from training.report import confusion, decisions, write_confusions, write_curves  # noqa: E402



class ArgumentError(ValueError):
    """A command-line value is out of range."""


USER_ERRORS = (DataError, DatasetError, SchemaError, CheckpointError, PretrainedUnavailable, ArgumentError)


def get_args_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--labels", required=True, help="label column of labels.parquet (ds, ir, ss, ec or a variant)")
    p.add_argument("--data", default="data/default/latest", help="dataset version folder (default: %(default)s)")
    p.add_argument("--backbone", default="efficientnet_b0", choices=sorted(BACKBONES), help="torchvision backbone (default: %(default)s)")
    p.add_argument("--no-depth", action="store_true", help="drop the depth head (and its loss)")
    p.add_argument("--pretrained", action="store_true", help="start from torchvision's ImageNet weights (needs them cached or network)")
    p.add_argument("--epochs", type=int, default=100, help="maximum epochs (default: %(default)s)")
    p.add_argument("--max-steps", type=int, default=None, help="stop after this many optimiser steps in total")
    p.add_argument("--batch-size", type=int, default=32, help="(default: %(default)s)")
    p.add_argument("--input-size", type=int, nargs=2, metavar=("H", "W"), default=list(SIZE),
                   help="network input height and width; crops are resized to it (default: the thesis %(default)s)")
    p.add_argument("--workers", type=int, default=0, help="DataLoader worker processes decoding and augmenting (default: %(default)s)")
    p.add_argument("--lr", type=float, default=5e-5, help="Adam learning rate (default: %(default)s)")
    p.add_argument("--schedule", choices=("plateau", "cosine"), default="plateau",
                   help="plateau: halve the lr when val loss stalls (thesis); cosine: warm-up then cosine to 0 over the budget "
                        "(default: %(default)s)")
    p.add_argument("--patience", type=int, default=5, help="early stopping: epochs without a better selection score (default: %(default)s)")
    p.add_argument("--select", choices=("replay", "loss"), default="replay",
                   help="best.pt: the epoch with the best replay gain on the val grids, or the lowest val loss; both are "
                        "recorded (default: %(default)s)")
    p.add_argument("--replay-steps", type=int, default=10, help="walk length of the selection replay (default: %(default)s)")
    p.add_argument("--depth-weight", type=float, default=0.8, help="weight of the depth MSE (default: %(default)s)")
    p.add_argument("--max-score", type=float, default=None,
                   help="drop training samples whose score is above this (ref used 0.85 on another score scale; "
                        "default: keep all, the drop count is printed)")
    p.add_argument("--seed", type=int, default=0, help="data order, augmentation and initialisation seed (default: %(default)s)")
    p.add_argument("--device", default="auto", help="auto (CUDA when present), cpu, cuda, cuda:N (default: %(default)s)")
    p.add_argument("--out", default="runs", help="runs root (default: %(default)s)")
    p.add_argument("--name", default=None, help="run folder name (default: <labels>-<backbone>-<depth|nodepth>)")
    p.add_argument("--resume", action="store_true", help="continue runs/<name>/last.pt exactly (same batches, same lr)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    return p


def check_args(args: argparse.Namespace) -> None:
    rules = [("--batch-size", 1 <= args.batch_size <= 4096, "between 1 and 4096"), ("--lr", 0 < args.lr <= 1, "in (0, 1]"),
             ("--epochs", args.epochs >= 1, ">= 1"), ("--patience", args.patience >= 1, ">= 1"),
             ("--max-steps", args.max_steps is None or args.max_steps >= 1, ">= 1"),
             ("--input-size", all(32 <= n <= 1024 for n in args.input_size), "two sizes in [32, 1024]"),
             ("--workers", 0 <= args.workers <= 64, "between 0 and 64"),
             ("--max-score", args.max_score is None or 0 < args.max_score <= 1, "in (0, 1]"),
             ("--depth-weight", args.depth_weight >= 0, ">= 0")]
    for flag, ok, allowed in rules:
        if not ok:
            raise ArgumentError(f"{flag} {getattr(args, flag[2:].replace('-', '_'))!r} is out of range; must be {allowed}")


def cosine_with_warmup(total_steps: int, warmup: int = 100):
    """lr factor per optimiser step: linear warm-up, then a cosine down to 0 at `total_steps`."""
    import math

    def factor(step: int) -> float:
        if step < warmup:
            return (step + 1) / warmup
        return 0.5 * (1 + math.cos(math.pi * min(1.0, (step - warmup) / max(1, total_steps - warmup))))
    return factor


def pick_device(name: str) -> torch.device:
    if name == "auto":
        name = "cuda" if torch.cuda.is_available() else "cpu"
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise ArgumentError(f"--device {name!r}: CUDA is not available here; use --device cpu")
    if name == "cpu" and "OMP_NUM_THREADS" not in os.environ:
        torch.set_num_threads(max(1, min(4, os.cpu_count() or 1)))
    return torch.device(name)


def train_one_epoch(model, spec, epoch, skip, optimizer, scheduler, device, state, args, bar) -> dict:
    model.train()
    sums, count = {}, 0
    for batch in batches(spec, epoch, skip_batches=skip, workers=args.workers):
        batch = {k: v.to(device) if torch.is_tensor(v) else v for k, v in batch.items()}
        with torch.autocast(device_type=device.type, dtype=torch.bfloat16, enabled=device.type == "cuda"):
            out = model(batch["image"])
        losses = hydra_loss(out, batch, args.depth_weight)
        optimizer.zero_grad(set_to_none=True)
        losses["total"].backward()
        optimizer.step()
        if args.schedule == "cosine":
            scheduler.step()
        state["step"] += 1
        state["batch_in_epoch"] += 1
        n = len(batch["key"])
        count += n
        for k, v in losses.items():
            sums[k] = sums.get(k, 0.0) + float(v.detach()) * n
        bar.update(n)
        bar.set_postfix(loss=f"{float(losses['total'].detach()):.3f}", step=state["step"])
        if args.max_steps is not None and state["step"] >= args.max_steps:
            break
    return {k: v / max(count, 1) for k, v in sums.items()}


@torch.no_grad()
def evaluate(model, spec, device, args, none_threshold: float = 0.0) -> tuple[dict, dict]:
    """Validation losses, accuracy, agreement with the labels on their non-none axes, confusions."""
    model.eval()
    sums, count, preds, targets = {}, 0, {"h": [], "v": []}, {"h": [], "v": []}
    for batch in batches(spec, epoch=0, workers=args.workers):
        batch = {k: v.to(device) if torch.is_tensor(v) else v for k, v in batch.items()}
        with torch.autocast(device_type=device.type, dtype=torch.bfloat16, enabled=device.type == "cuda"):
            out = model(batch["image"])
        losses = hydra_loss(out, batch, args.depth_weight)
        n = len(batch["key"])
        count += n
        for k, v in losses.items():
            sums[k] = sums.get(k, 0.0) + float(v.detach()) * n
        for axis in ("h", "v"):
            probs = torch.softmax(out[axis].float(), dim=1).cpu()
            preds[axis].append(torch.from_numpy(axis_moves(probs.numpy(), none_threshold) + 1).long())
            targets[axis].append(decisions(batch[axis].cpu(), none_threshold))
    metrics = {k: v / max(count, 1) for k, v in sums.items()}
    confusions = {}
    for axis in ("h", "v"):
        p, t = torch.cat(preds[axis]), torch.cat(targets[axis])
        metrics[f"acc_{axis}"] = float((p == t).float().mean()) if len(t) else 0.0
        acting = t != 1
        metrics[f"agree_{axis}"] = float((p[acting] == t[acting]).float().mean()) if acting.any() else 0.0
        confusions[axis] = confusion(p, t).tolist()
    return metrics, confusions


def main(args: argparse.Namespace) -> int:
    check_args(args)
    device = pick_device(args.device)
    version = open_version(args.data)
    index = label_index(version, args.labels)
    label_hash = version.info.labels.get(args.labels, {}).get("hash", "unknown")
    model_args = ModelArgs(backbone=args.backbone, depth=not args.no_depth, pretrained=args.pretrained)
    run_dir = Path(args.out) / (args.name or f"{args.labels}-{args.backbone}-{'nodepth' if args.no_depth else 'depth'}")

    # data
    size = tuple(args.input_size)
    train_spec = DataSpec(version, index, "train", args.batch_size, args.seed, augment=True, shuffle=True,
                          max_score=args.max_score, input_size=size)
    val_spec = DataSpec(version, index, "val", args.batch_size, args.seed, input_size=size)
    kept, total = train_spec.size(), len(index.keys("train"))
    print(f"data: {version.info.version} labels {args.labels!r}: {kept} train samples "
          f"({total - kept} dropped by --max-score {args.max_score}), {val_spec.size()} val samples")
    if kept == 0 or val_spec.size() == 0:
        raise DataError(f"{version.path}: no train or val samples carry labels {args.labels!r}")

    # model, optimiser, state
    torch.manual_seed(args.seed)
    model = HydraNet(model_args).to(device)
    optimizer = torch.optim.Adam(model.parameters(), lr=args.lr)
    if args.schedule == "cosine":  # stepped per batch, over the whole budget
        steps_per_epoch = -(-kept // args.batch_size)
        total_steps = min(args.epochs * steps_per_epoch, args.max_steps or 10**12)
        scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, cosine_with_warmup(total_steps))
    else:
        scheduler = torch.optim.lr_scheduler.ReduceLROnPlateau(optimizer, factor=0.5, patience=2)
    state = {"epoch": 0, "batch_in_epoch": 0, "step": 0, "best_val": float("inf"), "best_selection": -float("inf"), "bad_epochs": 0}
    spec = version.info.labels.get(args.labels, {}).get("spec", {})
    none_threshold = none_threshold_of(spec)
    selection = ReplaySelection(version, args.labels, args.replay_steps, args.workers) if args.select == "replay" else None
    config = {k: v for k, v in vars(args).items() if k != "resume"}
    if args.resume:
        saved = load_checkpoint(run_dir / "last.pt")
        check_compatible(saved, version.info.version, args.labels, label_hash, model_args.to_dict())
        model.load_state_dict(saved["model"])
        optimizer.load_state_dict(saved["optimizer"])
        scheduler.load_state_dict(saved["scheduler"])
        state = saved["state"]
        torch.set_rng_state(saved["rng"])
        print(f"resumed {run_dir / 'last.pt'}: epoch {state['epoch']}, batch {state['batch_in_epoch']}, step {state['step']}")
    elif (run_dir / "last.pt").exists():
        raise CheckpointError(f"{run_dir} already holds a run; pass --resume to continue it or --name for a new one")
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "config.json").write_text(json.dumps(config, indent=2, sort_keys=True) + "\n")

    def checkpoint(path: Path) -> None:
        save_checkpoint(path, {"model": model.state_dict(), "optimizer": optimizer.state_dict(), "scheduler": scheduler.state_dict(),
                               "state": dict(state), "rng": torch.get_rng_state(), "model_args": model_args.to_dict(),
                               "config": config, "dataset_version": version.info.version, "label_column": args.labels,
                               "label_hash": label_hash})

    # loop
    history = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()] if args.resume and (run_dir / "metrics.jsonl").exists() else []
    while state["epoch"] < args.epochs and not (args.max_steps and state["step"] >= args.max_steps):
        start = time.perf_counter()
        remaining = max(kept - state["batch_in_epoch"] * args.batch_size, 0)
        with tqdm(total=remaining, unit="img", desc=f"epoch {state['epoch']}", disable=args.no_progress) as bar:
            train = train_one_epoch(model, train_spec, state["epoch"], state["batch_in_epoch"], optimizer, scheduler, device, state, args, bar)
        partial = bool(args.max_steps and state["step"] >= args.max_steps and state["batch_in_epoch"] * args.batch_size < kept)
        val, confusions = evaluate(model, val_spec, device, args, none_threshold)
        if selection is not None:
            val.update(selection(model, device, size, none_threshold))
        if not partial and args.schedule == "plateau":  # a stop inside an epoch leaves the scheduler as it was, for an exact resume
            scheduler.step(val["total"])
        row = {"epoch": state["epoch"], "step": state["step"], "partial_epoch": partial, "lr": optimizer.param_groups[0]["lr"],
               "seconds": round(time.perf_counter() - start, 2), **{f"train_{k}": v for k, v in train.items()},
               **{f"val_{k}": v for k, v in val.items()}, "confusion": confusions}
        history.append(row)
        with open(run_dir / "metrics.jsonl", "a") as fh:
            fh.write(json.dumps(row) + "\n")
        replayed = f" replay gain {100 * val['replay_gain']:+.2f} pts ({val['replay_fraction']:.2f} of the labels')" if selection else ""
        print(f"epoch {state['epoch']}{' (partial)' if partial else ''}: train {train.get('total', 0):.4f} "
              f"val {val['total']:.4f} acc h {val['acc_h']:.3f} v {val['acc_v']:.3f} "
              f"agreement h {val['agree_h']:.3f} v {val['agree_v']:.3f}{replayed}")
        write_curves(history, run_dir)
        write_confusions(confusions, run_dir)
        if partial:
            checkpoint(run_dir / "last.pt")  # resume continues this epoch
            if not (run_dir / "best.pt").exists():
                checkpoint(run_dir / "best.pt")  # the only model so far
            break
        state["epoch"] += 1
        state["batch_in_epoch"] = 0
        score = val["replay_gain"] if selection else -val["total"]
        improved = score > state["best_selection"]
        state["best_val"] = min(state["best_val"], val["total"])
        state["best_selection"] = max(state["best_selection"], score)
        state["bad_epochs"] = 0 if improved else state["bad_epochs"] + 1
        if improved:
            checkpoint(run_dir / "best.pt")
        checkpoint(run_dir / "last.pt")
        if state["bad_epochs"] >= args.patience:
            print(f"early stop: no better {args.select} score for {args.patience} epochs")
            break
    best = f"{state['best_val']:.4f}" if state["best_val"] < float("inf") else "none yet (no full epoch)"
    print(f"run: {run_dir} (step {state['step']}, best val loss {best}, best.pt by {args.select})")
    return 0


def cli(argv: list[str] | None = None) -> int:
    try:
        return main(get_args_parser().parse_args(argv))
    except USER_ERRORS as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(cli())
