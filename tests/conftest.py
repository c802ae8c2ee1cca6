"""Shared fixtures: the smoke dataset is built once per test session (real simulator, real models)."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

from pipelines.config import load_config  # noqa: E402
from pipelines.resolved import humans_dir

REPO = Path(__file__).resolve().parent.parent
SMOKE = REPO / "configs" / "smoke.toml"
THESIS_CHECKOUT_ENV = "ACTIVEFACE_THESIS_CHECKOUT"


def thesis_pack_dir() -> Path:
    """Where the thesis-pack configs look for the pack ($ACTIVEFACE_HUMANS or ../shared/assets/humans)."""
    return humans_dir(load_config(REPO / "configs" / "thesis.toml"))


# The only skips of the suite: material that is not in the repository and cannot be fetched from a registry.
_THESIS_PACK = thesis_pack_dir()
needs_thesis_pack = pytest.mark.skipif(
    not (_THESIS_PACK / "human_01" / "meta.json").is_file(),
    reason=f"needs the thesis human pack at {_THESIS_PACK} (research-only, not in the repository): build it with "
           "`activeface-humans --from <clone of github.com/Loufakis/active-perception-face-recognition> --out <dir>` "
           "and set ACTIVEFACE_HUMANS=<dir>")
needs_thesis_checkout = pytest.mark.skipif(
    not os.environ.get(THESIS_CHECKOUT_ENV),
    reason=f"needs a clone of github.com/Loufakis/active-perception-face-recognition: set {THESIS_CHECKOUT_ENV}=<its folder>")


@pytest.fixture(scope="session")
def smoke_run(tmp_path_factory):
    """(output root, version dir) of the smoke config swept with 2 workers."""
    from pipelines.cli import main

    out = tmp_path_factory.mktemp("smoke-data")
    assert main(["--config", str(SMOKE), "--out", str(out), "--workers", "2", "--no-progress"]) == 0
    latest = out / "smoke" / "latest"
    return out, latest.resolve()


@pytest.fixture
def smoke_copy(smoke_run, tmp_path):
    """A private copy of the smoke version, free to modify or corrupt."""
    import shutil

    _, path = smoke_run
    copy = tmp_path / path.name
    shutil.copytree(path, copy)
    return copy


@pytest.fixture(scope="session")
def smoke_labelled(smoke_run, tmp_path_factory):
    """A copy of the smoke version with the four thesis label columns (read-only for tests)."""
    import shutil

    from labelers.cli import main as labels

    _, path = smoke_run
    copy = tmp_path_factory.mktemp("smoke-labelled") / path.name
    shutil.copytree(path, copy)
    assert labels(["--data", str(copy), "--method", "all", "--no-figures"]) == 0
    return copy


@pytest.fixture
def smoke_config():
    return load_config(SMOKE)


def relist(version: Path, relative: str) -> None:
    """Record a changed file's size and sha256 in info.json, as if it had been written that way, so
    that the content validators (not the size check every command makes first) have to catch it."""
    import hashlib
    import json

    info = version / "info.json"
    data = json.loads(info.read_text())
    for entry in data["files"]:
        if entry["path"] == relative:
            entry["bytes"] = (version / relative).stat().st_size
            entry["sha256"] = hashlib.sha256((version / relative).read_bytes()).hexdigest()
    info.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")


@pytest.fixture(scope="session")
def converted_pack(tmp_path_factory):
    """A pack in the thesis's format (parts with textures, alpha brows), made by activeface-humans from
    PROTO files of generated humans: pack-format tests need no ../shared folder."""
    from pipelines import humans_cli
    from tests.protos import make_thesis_checkout

    root, _ = make_thesis_checkout(tmp_path_factory.mktemp("thesis"))
    out = tmp_path_factory.mktemp("converted") / "humans"
    assert humans_cli.main(["--from", str(root), "--out", str(out), "--quiet"]) == 0
    return out


@pytest.fixture(scope="session")
def built(request, tmp_path_factory):
    """(viewer index, eval media index, replay media index) for the labelled smoke version (with its card) and a short
    eval and replay with media: the pages the browser tests open. ACTIVEFACE_BROWSER_VERSION=<a labelled version>
    opens another one instead (the default version, as `make card` builds it for a user)."""
    import shutil

    from datacards.card import write_card
    from schemas.info import open_version
    from training.evaluate import main as evaluate
    from training.replay import main as replay

    source = Path(os.environ.get("ACTIVEFACE_BROWSER_VERSION") or request.getfixturevalue("smoke_labelled"))
    root = tmp_path_factory.mktemp("viewer")
    version = root / source.name
    shutil.copytree(source, version)
    write_card(open_version(version))
    assert evaluate(["--data", str(version), "--policies", "stay,oracle,parallax", "--episodes", "2", "--steps", "3",
                     "--media", "1", "--workers", "1", "--out", str(root / "eval"), "--no-progress"]) == 0
    assert replay(["--data", str(version), "--media", "1", "--out", str(root / "replay"), "--no-progress"]) == 0
    return version / "viewer" / "index.html", root / "eval" / "media" / "index.html", root / "replay" / "media" / "index.html"
