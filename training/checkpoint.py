"""Checkpoints: written atomically, with everything needed for an exact resume.

    save_checkpoint(run_dir / "last.pt", state)          # temp file + os.replace
    state = load_checkpoint(run_dir / "last.pt")
    check_compatible(state, dataset_version="v1.0.0-…", label_hash="…")

A checkpoint holds model args, the resolved training config, the dataset version id,
the label column and its spec hash, epoch / step position, optimiser, scheduler and
RNG state, and the best validation loss so far.
"""

from __future__ import annotations

from pathlib import Path

import torch

from core.errors import UserError
from core.files import atomic_path


class CheckpointError(UserError, RuntimeError):
    """A checkpoint is missing, unreadable or does not fit the requested run."""


def save_checkpoint(path: Path, state: dict) -> Path:
    with atomic_path(path) as tmp:
        torch.save(state, tmp)
    return path


def load_checkpoint(path: Path) -> dict:
    if not path.is_file():
        raise CheckpointError(f"{path}: no checkpoint to resume from; start the run without --resume")
    try:
        return torch.load(path, map_location="cpu", weights_only=False)
    except Exception as exc:
        raise CheckpointError(f"{path}: unreadable checkpoint ({exc}); delete it or start a new run") from exc


def check_compatible(state: dict, dataset_version: str, label_column: str, label_hash: str, model_args: dict) -> None:
    """Refuse to resume on another dataset, label spec or model."""
    checks = [
        ("dataset version", state["dataset_version"], dataset_version),
        ("label column", state["label_column"], label_column),
        ("label spec hash", state["label_hash"], label_hash),
        ("model", state["model_args"], model_args),
    ]
    for what, saved, now in checks:
        if saved != now:
            raise CheckpointError(f"cannot resume: the checkpoint was trained with {what} {saved!r}, this run asks for {now!r}; "
                                  "start a new run (another --name) or resume with the original settings")
