"""Fault injection for the crash tests: ACTIVEFACE_FAILPOINT=<name>:<n> kills the process at the n-th hit.

    ACTIVEFACE_FAILPOINT=shard_write:5 python -m pipelines.cli --config configs/smoke.toml --workers 1

The kill is SIGKILL (no cleanup, no finally blocks), the harshest crash a run can meet.
Unset (the default), `hit` costs one dictionary lookup.
"""

from __future__ import annotations

import os
import signal

ENV = "ACTIVEFACE_FAILPOINT"
_hits: dict[str, int] = {}


def hit(name: str) -> None:
    spec = os.environ.get(ENV)
    if not spec:
        return
    target, _, count = spec.partition(":")
    if target != name:
        return
    _hits[name] = _hits.get(name, 0) + 1
    if _hits[name] >= int(count or 1):
        os.kill(os.getpid(), signal.SIGKILL)
