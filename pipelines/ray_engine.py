"""Ray engine: the same per-item work as the local process pool, on Ray actors.

    from pipelines.ray_engine import ray_map
    for result in ray_map(init_worker, (setup,), run_episode, plans, workers=2):   # results in input order
        ...

A local Ray instance by default; an existing cluster when RAY_ADDRESS is set. Each actor
runs `init(*init_args)` once (its GL context, face models), then `fn(item)` per item.
Ray is an optional extra: `pip install .[ray]` (make setup installs it).
"""

from __future__ import annotations

import os
from typing import Callable, Iterable, Iterator

from pipelines.pools import RESUME_HINT, WorkerDied

ENV = {k: os.environ.get(k, v) for k, v in (("MUJOCO_GL", "egl"), ("OMP_WAIT_POLICY", "PASSIVE"),
                                              ("OMP_NUM_THREADS", "1"))}


class RayUnavailable(RuntimeError):
    """Ray is not installed or cannot start."""


def ray_map(init: Callable, init_args: tuple, fn: Callable, items: Iterable, workers: int) -> Iterator:
    try:
        import ray
        from ray.util import ActorPool
    except ImportError as exc:
        raise RayUnavailable("--engine ray needs the ray extra: pip install '.[ray]' (make setup installs it)") from exc
    address = os.environ.get("RAY_ADDRESS")
    if not ray.is_initialized():
        options = {"include_dashboard": False, "log_to_driver": False, "runtime_env": {"env_vars": ENV}}
        try:
            # a local instance gets every core, so later calls with more workers still fit
            ray.init(address=address, **options) if address else ray.init(num_cpus=max(workers, os.cpu_count() or 1), **options)
        except Exception as exc:  # connection refused, no /dev/shm, ...
            raise RayUnavailable(f"Ray could not start ({'RAY_ADDRESS=' + address if address else 'local instance'}): {exc}") from exc

    @ray.remote(num_cpus=1)
    class Worker:
        def __init__(self):
            init(*init_args)

        def run(self, item):
            return fn(item)

    actors = [Worker.remote() for _ in range(workers)]
    try:
        yield from ActorPool(actors).map(lambda actor, item: actor.run.remote(item), list(items))
    except ray.exceptions.RayActorError as exc:
        raise WorkerDied(f"a Ray worker died ({type(exc).__name__}); {RESUME_HINT}") from None
    finally:
        for actor in actors:
            ray.kill(actor)
