"""`make publish`: a hub-ready folder of a dataset version, and an optional upload.

    from datacards.publish import export_version, push_folder
    folder = export_version(version, Path("dist"))      # dist/<name>-<version>/, card checked
    push_folder(folder, "org/activeface-default")        # needs network and a token

The folder holds the card, its figures, the files the card's configs name and every
data file of info.json (the WebDataset shards too), in the same relative layout, so
`load_dataset(folder, config)` works there as in the version folder.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from core.errors import UserError
from datacards.card import CARD_FILE, split_front_matter
from datacards.rules import check_card
from schemas.info import FIGURES_DIR, INFO_FILE, DatasetVersion


class PublishError(UserError, RuntimeError):
    """Publishing cannot proceed (the message says why and the fix)."""


def export_version(version: DatasetVersion, dist: Path) -> Path:
    problems = check_card(version)
    if problems:
        raise PublishError(f"{version.file(CARD_FILE)}: the card fails its checks; run `make card` first:\n  " + "\n  ".join(problems))
    meta, _ = split_front_matter(version.file(CARD_FILE).read_text())
    files = {CARD_FILE, INFO_FILE}
    for config in meta["configs"]:
        for entry in config["data_files"]:
            files |= {str(p.relative_to(version.path)) for p in version.path.glob(entry["path"])}
    files |= {entry.path for entry in version.info.files}  # shards too: the training format
    files |= {str(p.relative_to(version.path)) for p in version.file(FIGURES_DIR).glob("*.png")}
    target = dist / f"{version.info.name}-{version.info.version}"
    tmp = dist / f".tmp-{target.name}-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    for relative in sorted(files):
        destination = tmp / relative
        destination.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(version.path / relative, destination)
    if target.exists():
        shutil.rmtree(target)
    os.replace(tmp, target)
    return target


def push_preflight(repo_id: str) -> str:
    """The token to push with; PublishError before anything is done when offline or without one."""
    if "/" not in repo_id or repo_id.count("/") != 1:
        raise PublishError(f"PUSH={repo_id!r} is not a hub repo id like 'org/name'")
    if os.environ.get("HF_HUB_OFFLINE", "0") not in ("0", "", "false", "False"):
        raise PublishError("HF_HUB_OFFLINE is set: cannot push offline; unset it and retry with network access")
    from huggingface_hub import get_token

    token = get_token()
    if not token:
        raise PublishError("no Hugging Face token configured: set HF_TOKEN or run `hf auth login`, then retry")
    return token


def push_folder(folder: Path, repo_id: str, token: str) -> str:
    from huggingface_hub import HfApi

    api = HfApi(token=token)
    try:
        api.create_repo(repo_id, repo_type="dataset", private=True, exist_ok=True)
        commit = api.upload_folder(folder_path=str(folder), repo_id=repo_id, repo_type="dataset",
                                   commit_message=f"activeface {folder.name}")
    except Exception as exc:  # network and auth errors come in many types
        raise PublishError(f"upload to {repo_id!r} failed: {exc}") from exc
    return str(getattr(commit, "commit_url", commit))
