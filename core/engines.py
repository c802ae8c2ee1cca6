"""Where per-item work runs: spawned local processes or Ray actors, behind one signature.

    from core.engines import ENGINES
    for result in ENGINES["local"](init, (setup,), fn, items, workers=2, ordered=True):
        ...

Each worker runs `init(*init_args)` once (its GL context, face models), then `fn(item)`
per item. `multiprocessing.Pool` waits forever for a task whose worker was killed (the
OOM killer, a failing initializer); a ProcessPoolExecutor marks itself broken, which
becomes WorkerDied. Local workers start with `spawn`, so no GL or dlib state is
inherited. Ray is an optional extra (`pip install .[ray]`, make setup installs it): a
local instance by default, the cluster at RAY_ADDRESS when set; Ray yields in input order.
"""

from __future__ import annotations

import multiprocessing as mp
import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from typing import Callable, Iterable, Iterator

from core.env import worker_env
from core.errors import UserError
from core.registry import Registry


class WorkerDied(UserError, RuntimeError):
    """A worker process (local or a Ray actor) ended without finishing its item."""


class RayUnavailable(UserError, RuntimeError):
    """Ray is not installed or cannot start."""


RESUME_HINT = "rerun the same command to resume (finished work is kept); if it recurs, use fewer workers or check memory"
ENGINES: Registry[Callable[..., Iterator]] = Registry("engine")


@ENGINES.register("local")
def process_map(init: Callable, init_args: tuple, fn: Callable, items: Iterable, workers: int, ordered: bool = False) -> Iterator:
    """fn(item) on `workers` spawned processes that each ran init(*init_args); results in input order if `ordered`."""
    with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"), initializer=init, initargs=init_args) as pool:
        futures: list = []
        try:
            for item in items:  # a worker may die while items are still being handed out
                futures.append(pool.submit(fn, item))
            for future in (futures if ordered else as_completed(futures)):
                yield future.result()
        except BrokenProcessPool as exc:
            raise WorkerDied(f"a worker process died ({exc}); {RESUME_HINT}") from None
        finally:
            for future in futures:
                future.cancel()


@ENGINES.register("ray")
def ray_map(init: Callable, init_args: tuple, fn: Callable, items: Iterable, workers: int, ordered: bool = True) -> Iterator:
    """fn(item) on `workers` Ray actors that each ran init(*init_args); always in input order."""
    try:
        import ray
        from ray.util import ActorPool
    except ImportError as exc:
        raise RayUnavailable("--engine ray needs the ray extra: pip install '.[ray]' (make setup installs it)") from exc
    address = os.environ.get("RAY_ADDRESS")
    if not ray.is_initialized():
        options = {"include_dashboard": False, "log_to_driver": False, "runtime_env": {"env_vars": worker_env()}}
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
