"""Checkpoints: written atomically, loaded without running code, checked before use.

    save_checkpoint(run_dir / "last.pt", state)          # temp file + os.replace
    state = load_checkpoint(run_dir / "last.pt")         # weights_only: tensors and plain data only
    check_compatible(state, dataset_version="v1.0.0-…", label_hash="…")
    activeface-checkpoint convert old.pt new.pt --trust   # re-save a trusted file with plain data only

A checkpoint holds model args, the resolved training config, the dataset version id,
the label column and its spec hash, epoch / step position, optimiser, scheduler and
RNG state, and the best validation loss so far: tensors, numbers, strings, lists and
dicts, nothing else.

Why `torch.load(weights_only=True)` and not safetensors + JSON: the whole state (optimiser
and scheduler included, for an exact resume) is tensors and plain data already, so one
restricted unpickler covers it and old checkpoints keep loading; torch's weights-only
unpickler refuses every global that is not a tensor type (no `__reduce__` runs), and
`check_state` then refuses any file whose fields are not what the trainer writes.
"""

from __future__ import annotations

import dataclasses
import os
import pickle
import re
import zipfile
from pathlib import Path

from core.errors import UserError
from core.files import atomic_path

CONVERT = "activeface-checkpoint convert {path} <new.pt> --trust"
POLICY_KEYS = ("model", "model_args", "config", "label_column", "dataset_version")  # what a policy needs
RESUME_KEYS = POLICY_KEYS + ("optimizer", "scheduler", "state", "rng", "label_hash")  # what an exact resume needs


class CheckpointError(UserError, RuntimeError):
    """A checkpoint is missing, unreadable, unsafe or does not fit the requested run."""


def save_checkpoint(path: Path, state: dict) -> Path:
    import torch  # here, not at the top: --help answers without it
    with atomic_path(path) as tmp:
        torch.save(state, tmp)
    return path


def check_archive(path: Path, missing_fix: str) -> None:
    """CheckpointError unless `path` is a file in torch's zip format (what every checkpoint reader checks first)."""
    if not path.is_file():
        raise CheckpointError(f"{path}: no checkpoint there; {missing_fix}")
    if not zipfile.is_zipfile(path):
        raise CheckpointError(f"{path}: not a checkpoint of activeface-train (not a torch zip archive); pass a best.pt or last.pt it wrote")


def load_checkpoint(path: str | Path, resume: bool = False) -> dict:
    """The state of a train.py checkpoint; CheckpointError (one line) for anything else."""
    import torch  # here, not at the top: --help answers without it
    path = Path(path)
    check_archive(path, "start the run without --resume" if resume else "train one with `activeface-train` or fix the path")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:
        if re.search(r"unsupported (global|operand)", str(exc), flags=re.I):  # torch words it both ways
            raise CheckpointError(f"{path}: refused: it holds Python objects other than tensors and plain data, which could run code "
                                  f"when loaded; if you trust its source, convert it: {CONVERT.format(path=path)}") from exc
        raise CheckpointError(f"{path}: unreadable checkpoint (damaged archive); delete it or train again") from exc
    except Exception as exc:  # truncated or damaged archives fail in many ways inside torch
        raise CheckpointError(f"{path}: unreadable checkpoint ({type(exc).__name__}); delete it or train again") from exc
    check_state(state, path, RESUME_KEYS if resume else POLICY_KEYS)
    return state


def check_state(state, path: Path, keys: tuple[str, ...]) -> None:
    """Refuse a file whose contents are not what the trainer writes (a foreign or hand-made checkpoint)."""
    import torch

    from training.net.model import ModelArgs

    foreign = f"{path}: not a checkpoint of activeface-train"
    if not isinstance(state, dict):
        raise CheckpointError(f"{foreign} (holds a {type(state).__name__}, not its state dict); pass a best.pt or last.pt it wrote")
    missing = [k for k in keys if k not in state]
    if missing:
        raise CheckpointError(f"{foreign} (lacks {missing}); pass a best.pt or last.pt it wrote")
    if not isinstance(state["model"], dict) or not all(isinstance(k, str) and torch.is_tensor(v) for k, v in state["model"].items()):
        raise CheckpointError(f"{foreign}: 'model' is not a state dict of named tensors")
    fields = {f.name: f.type for f in dataclasses.fields(ModelArgs)}
    args = state["model_args"]
    if not isinstance(args, dict) or set(args) - set(fields) or not isinstance(args.get("backbone"), str):
        raise CheckpointError(f"{foreign}: 'model_args' {args!r} is not a set of {sorted(fields)}")
    for key, value in (("config", state["config"]), ("label_column", state["label_column"]), ("dataset_version", state["dataset_version"])):
        if not isinstance(value, dict if key == "config" else str):
            raise CheckpointError(f"{foreign}: {key!r} is a {type(value).__name__}")
    size = state["config"].get("input_size")
    if size is not None and not (isinstance(size, (list, tuple)) and len(size) == 2 and all(type(n) is int and 32 <= n <= 1024 for n in size)):
        raise CheckpointError(f"{foreign}: config.input_size {size!r} is not two sizes in [32, 1024]")


def load_policy_model(path: str | Path, device: str = "cpu"):
    """(HydraNet in eval mode, its state) of a checkpoint; a model that does not fit its state dict is refused."""
    from training.net.model import HydraNet, ModelArgs

    state = load_checkpoint(path)
    try:
        model = HydraNet(ModelArgs(**{**state["model_args"], "pretrained": False}))
        model.load_state_dict(state["model"])
    except (RuntimeError, KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(f"{path}: its weights do not fit the model it names ({str(exc).splitlines()[0][:160]}); "
                              "pass a checkpoint activeface-train wrote") from exc
    return model.to(device).eval(), state


def check_compatible(state: dict, dataset_version: str, label_column: str, label_hash: str, model_args: dict) -> None:
    """Refuse to resume on another dataset, label spec or model."""
    checks = [
        ("dataset version", state["dataset_version"], dataset_version),
        ("label column", state["label_column"], label_column),
        ("label spec hash", state["label_hash"], label_hash),
        ("model", {"views": 1, **state["model_args"]}, model_args),  # runs from before two views had one
    ]
    for what, saved, now in checks:
        if saved != now:
            raise CheckpointError(f"cannot resume: the checkpoint was trained with {what} {saved!r}, this run asks for {now!r}; "
                                  "start a new run (another --name) or resume with the original settings")


def plain(value):
    """`value` with every container rebuilt from dicts, lists, tuples, numbers, strings and tensors; TypeError otherwise."""
    import torch  # here, not at the top: --help answers without it
    if torch.is_tensor(value):
        return value.detach().clone()
    if isinstance(value, dict):
        return {plain(k): plain(v) for k, v in value.items()}
    if type(value) in (list, tuple):
        return type(value)(plain(v) for v in value)
    if value is None or type(value) in (bool, int, float, str):
        return value
    if isinstance(value, os.PathLike):  # argparse values of older runs
        return os.fspath(value)
    raise TypeError(f"{type(value).__module__}.{type(value).__qualname__}")


def convert(source: Path, target: Path) -> Path:
    """Re-save a trusted checkpoint with the trainer's fields only, as plain data (this load runs the file's code)."""
    import torch  # here, not at the top: --help answers without it
    check_archive(source, "pass the path of the old best.pt or last.pt")
    try:
        state = torch.load(source, map_location="cpu", weights_only=False)
    except Exception as exc:  # a damaged archive fails in many ways inside torch and pickle
        raise CheckpointError(f"{source}: unreadable checkpoint ({type(exc).__name__}); it cannot be converted") from exc
    if not isinstance(state, dict):
        raise CheckpointError(f"{source}: not a checkpoint of activeface-train (holds a {type(state).__name__})")
    try:
        kept = {k: plain(state[k]) for k in RESUME_KEYS if k in state}
    except TypeError as exc:
        raise CheckpointError(f"{source}: a field holds a {exc}, which a checkpoint cannot keep") from exc
    check_state(kept, source, POLICY_KEYS)
    save_checkpoint(target, kept)
    load_checkpoint(target)  # the result loads safely
    return target
