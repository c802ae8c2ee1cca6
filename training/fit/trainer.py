"""The training loop behind `train.py`: data, model, optimiser, epochs, checkpoints, selection.

    from training.fit.trainer import fit
    fit(settings)    # a training.fit.settings.TrainSettings; writes runs/<name>/

Reads top to bottom: build data -> build model -> loop -> checkpoint.
"""


from __future__ import annotations

import json
import os
import shutil
import time
from pathlib import Path

import torch
from tqdm import tqdm

from core.errors import ArgumentError
from core.files import json_text, write_text_atomic
from schemas.info import open_version
from training.crops.reader import DataError
from training.fit.data import DataSpec, batches, label_index
from training.fit.report import confusion, decisions, write_confusions, write_curves
from training.fit.settings import TrainSettings
from training.net.checkpoint import CheckpointError, check_compatible, load_checkpoint, save_checkpoint
from training.net.model import HydraNet, ModelArgs, hydra_loss
from training.offline.engine import ReplaySelection
from training.policies.moves import axis_moves, none_threshold_of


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
        if not torch.isfinite(losses["total"]):
            raise ArgumentError(f"the training loss became {float(losses['total'])} at step {state['step']}; "
                                "lower --lr (or --depth-weight) and start a new run")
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


def fit(args: TrainSettings) -> int:
    """Train into runs/<name>/; a run refused or stopped before its first checkpoint leaves no folder behind."""
    run_dir = Path(args.out) / run_name(args)
    fresh = not run_dir.exists()
    try:
        return _fit(args, run_dir)
    except BaseException:
        if fresh and run_dir.is_dir() and not any(run_dir.glob("*.pt")):
            shutil.rmtree(run_dir, ignore_errors=True)
        raise


def run_name(args: TrainSettings) -> str:
    return args.name or f"{args.labels}-{args.backbone}-{'nodepth' if args.no_depth else 'depth'}"


def _fit(args: TrainSettings, run_dir: Path) -> int:
    device = pick_device(args.device)
    version = open_version(args.data)
    index = label_index(version, args.labels)
    label_hash = version.info.label_hash(args.labels)
    model_args = ModelArgs(backbone=args.backbone, depth=not args.no_depth, pretrained=args.pretrained, views=args.views)
    saved = None  # the run to continue: read (safely) and checked before any data or model is built
    if args.resume:
        saved = load_checkpoint(run_dir / "last.pt", resume=True)
        check_compatible(saved, version.info.version, args.labels, label_hash, model_args.to_dict())
    elif (run_dir / "last.pt").exists():
        raise CheckpointError(f"{run_dir} already holds a run; pass --resume to continue it or --name for a new one")

    # data
    size = tuple(args.input_size)
    train_spec = DataSpec(version, index, "train", args.batch_size, args.seed, augment=True, shuffle=True,
                          max_score=args.max_score, input_size=size, views=args.views)
    val_spec = DataSpec(version, index, "val", args.batch_size, args.seed, input_size=size, views=args.views)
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
    spec = version.info.label_spec(args.labels)
    none_threshold = none_threshold_of(spec)
    selection = ReplaySelection(version, args.labels, args.replay_steps, args.workers) if args.select == "replay" else None
    config = args.run_config()
    if saved is not None:
        try:
            model.load_state_dict(saved["model"])
            optimizer.load_state_dict(saved["optimizer"])
            scheduler.load_state_dict(saved["scheduler"])
            state = {**state, **{k: saved["state"][k] for k in state}}
            torch.set_rng_state(saved["rng"])
        except (RuntimeError, KeyError, TypeError, ValueError, IndexError) as exc:
            raise CheckpointError(f"{run_dir / 'last.pt'}: its training state does not fit this run ({type(exc).__name__}); "
                                  "start a new run (another --name)") from exc
        print(f"resumed {run_dir / 'last.pt'}: epoch {state['epoch']}, batch {state['batch_in_epoch']}, step {state['step']}")
    run_dir.mkdir(parents=True, exist_ok=True)
    write_text_atomic(run_dir / "config.json", json_text(config, sort_keys=True))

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
            fh.write(json_text(row, indent=None))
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


