"""core.engines: local worker pools."""

from __future__ import annotations

import numpy as np

_PAYLOAD_DIGEST = None


def _keep_digest(payload: bytes) -> None:
    import hashlib
    import time

    global _PAYLOAD_DIGEST
    _PAYLOAD_DIGEST = (hashlib.sha256(payload).hexdigest(), time.time())
    time.sleep(0.5)  # a worker still starting when the other is ready shows as a gap of this much or more


def _report(item: int) -> tuple[int, str, float, int]:
    import os
    import time

    time.sleep(0.2)  # items long enough that both workers take some
    return item, _PAYLOAD_DIGEST[0], _PAYLOAD_DIGEST[1], os.getpid()


def test_local_workers_get_large_init_args_intact_and_start_together():
    """Init arguments over a pipe's 64 KiB (a gallery is ~100 KiB) made spawned workers start one after the
    other (~4 s apart): they now travel through a file and every worker starts at once."""
    import hashlib

    from core.engines import process_map

    payload = np.random.default_rng(0).bytes(1_000_000)
    results = list(process_map(_keep_digest, (payload,), _report, range(8), workers=2, ordered=True))
    assert [r[0] for r in results] == list(range(8))
    assert {r[1] for r in results} == {hashlib.sha256(payload).hexdigest()}
    ready = {pid: at for _, _, at, pid in results}
    assert len(ready) == 2  # both workers took items
    assert max(ready.values()) - min(ready.values()) < 0.5, ready  # initialised side by side, not in turn


def _environment_value(item: int) -> str | None:
    import os

    return os.environ.get("ACTIVEFACE_TEST_VALUE")


def test_local_workers_see_the_environment_of_the_moment_the_pool_starts(monkeypatch):
    """Workers fork from a server started earlier: they must still see the parent's environment as it is
    when the pool starts (a cache folder set in the meantime, say), as spawned workers did."""
    from core.engines import process_map, start_workers

    start_workers("tests.core.test_engines")
    monkeypatch.setenv("ACTIVEFACE_TEST_VALUE", "set after the server started")
    assert set(process_map(_keep_digest_free_init, (), _environment_value, range(2), workers=2)) == {"set after the server started"}


def _keep_digest_free_init() -> None:
    pass
