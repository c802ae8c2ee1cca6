"""A small imitation net on the smoke version, the RL trainers' starting point (module-scoped per test file)."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="package")
def imitation(smoke_run, tmp_path_factory):
    """(version dir, trial.pt, crop cache root): a trial net reading crops, cell features and the moves left, as `make policy`'s."""
    from training.trial.__main__ import main

    _, version = smoke_run
    out = tmp_path_factory.mktemp("imitation")
    cache = tmp_path_factory.mktemp("rl-cache")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("XDG_CACHE_HOME", str(cache))
        patch.delenv("ACTIVEFACE_CACHE", raising=False)
        assert main(["--data", str(version), "--out", str(out / "t"), "--width", "8", "--epochs", "2", "--inputs", "rgb,depth,cell,left",
                     "--workers", "0", "--threads", "1", "--matrix", "", "--no-progress"]) == 0
    return version, out / "t" / "trial.pt", cache


@pytest.fixture
def rl_cache(imitation, monkeypatch):
    """The imitation's crop cache as this test's machine cache."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(imitation[2]))
    monkeypatch.delenv("ACTIVEFACE_CACHE", raising=False)
    return imitation
