"""Where per-item work runs: spawned local processes or Ray actors, behind one signature.

    from core.engines import ENGINES
    for result in ENGINES["local"](init, (setup,), fn, items, workers=2, ordered=True):
        ...

Each worker runs `init(*init_args)` once (its GL context, face models), then `fn(item)`
per item. `multiprocessing.Pool` waits forever for a task whose worker was killed (the
OOM killer, a failing initializer); a ProcessPoolExecutor marks itself broken, which
becomes WorkerDied. Local workers are forked from a `forkserver` (`spawn` where there is
none): a clean process that has imported the modules of `init` and `fn` once (torch,
MuJoCo, dlib: ~4 s), so no GL or dlib state is inherited and a worker starts in about a
second. `start_workers(module)` starts that server early, beside the parent's own work.
`init_args` travel through a file, with the parent's environment as it is when the pool starts
(a forked worker would otherwise have the server's): a spawned child reads its pipe only after
importing, so arguments over the pipe's 64 KiB (a gallery) made the workers start one after another.
Ray is an optional extra (`pip install .[ray]`, make setup-dev installs it): a local instance by
default, the cluster at RAY_ADDRESS when set; Ray yields in input order.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import pickle
import sys
import tempfile
from collections import deque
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


def _local_context(modules: Iterable[str] = ()) -> mp.context.BaseContext:
    """The forkserver context, its server preloading `modules` (when it is not running yet); spawn where there is none."""
    if "forkserver" not in mp.get_all_start_methods():
        return mp.get_context("spawn")
    from multiprocessing import forkserver

    context = mp.get_context("forkserver")
    if getattr(forkserver._forkserver, "_forkserver_pid", None) is None:  # preloads are fixed when the server starts
        context.set_forkserver_preload(sorted({"core.env", *modules}))
    return context


def start_workers(*modules: str) -> None:
    """Start the worker server now, importing `modules` in the background, so that later pools start at once."""
    context = _local_context(modules)
    if context.get_start_method() == "forkserver":
        from multiprocessing import forkserver

        forkserver.ensure_running()


def _init_from_file(init: Callable, path: str) -> None:
    """A worker's start: the parent's environment as it is now (a forked worker has the server's, from when
    the server started), then init(*init_args)."""
    with open(path, "rb") as handle:
        environment, init_args = pickle.load(handle)
    os.environ.clear()
    os.environ.update(environment)
    init(*init_args)


@ENGINES.register("local")
def process_map(init: Callable, init_args: tuple, fn: Callable, items: Iterable, workers: int, ordered: bool = False) -> Iterator:
    """fn(item) on `workers` local processes that each ran init(*init_args); results in input order if `ordered`."""
    context = _local_context({init.__module__, fn.__module__})
    with tempfile.TemporaryDirectory(prefix="activeface-workers-") as folder:
        args_file = os.path.join(folder, "init_args.pickle")
        with open(args_file, "wb") as handle:
            pickle.dump((dict(os.environ), init_args), handle, protocol=pickle.HIGHEST_PROTOCOL)
        yield from _pool_map(context, init, args_file, fn, items, workers, ordered)


def _pool_map(context, init: Callable, args_file: str, fn: Callable, items: Iterable, workers: int, ordered: bool) -> Iterator:
    """process_map's pool, its workers started by _init_from_file(init, args_file)."""
    with ProcessPoolExecutor(workers, mp_context=context, initializer=_init_from_file, initargs=(init, args_file)) as pool:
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
def ray_map(init: Callable, init_args: tuple, fn: Callable, items: Iterable, workers: int, ordered: bool = True,
            start_timeout: float = 300.0) -> Iterator:
    """fn(item) on `workers` Ray actors that each ran init(*init_args); always in input order.

    An actor lost with its node (a killed raylet, a node taken away) hands its item to the
    actors still alive; when none is left, new ones are started wherever the cluster has a
    free CPU (WorkerDied if none starts within `start_timeout` s). `fn` must be repeatable:
    a resubmitted item runs again from the start (sweep scenes are: each writes its files atomically).
    """
    ray = _ray(workers)

    @ray.remote(num_cpus=1)
    class Worker:
        def __init__(self):
            init(*init_args)

        def run(self, item):
            return fn(item)

    items = list(items)
    queue, idle = deque(range(len(items))), [Worker.remote() for _ in range(workers)]
    pending: dict = {}  # object ref -> (item index, actor)
    done: dict[int, object] = {}
    lost, next_out, fresh = 0, 0, set()  # fresh: ids of actors started after every earlier one was lost
    try:
        while next_out < len(items):
            while idle and queue:
                actor, index = idle.pop(), queue.popleft()
                pending[actor.run.remote(items[index])] = (index, actor)
            waiting_on_fresh = all(id(a) in fresh for _, a in pending.values())
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=start_timeout if waiting_on_fresh else None)
            if not ready:
                raise WorkerDied(f"no Ray worker started again within {start_timeout:.0f} s after {lost} were lost; "
                                 f"add nodes or CPUs to the cluster, then {RESUME_HINT}")
            index, actor = pending.pop(ready[0])
            try:
                done[index] = ray.get(ready[0])
                idle.append(actor)
            except ray.exceptions.RayTaskError as exc:  # fn raised: the user's error, not Ray's wrapper
                cause = getattr(exc, "cause", None)
                raise (cause if isinstance(cause, Exception) else exc) from None
            except ray.exceptions.RayActorError:  # the actor died with its process or node: run the item elsewhere
                lost += 1
                print(f"ray: a worker was lost (its process or node died); item {index} runs again on another worker",
                      file=sys.stderr, flush=True)
                if lost > 4 * max(workers, len(items)):
                    raise WorkerDied(f"Ray workers keep dying ({lost} lost); {RESUME_HINT}") from None
                queue.appendleft(index)
                if not idle and not any(a is not actor for _, a in pending.values()):
                    idle.append(Worker.remote())  # none alive: a fresh actor, placed wherever a CPU is free
                    fresh.add(id(idle[-1]))
            while next_out in done:
                yield done.pop(next_out)
                next_out += 1
    finally:
        for actor in {id(a): a for a in idle + [a for _, a in pending.values()]}.values():
            ray.kill(actor)


def _ray(workers: int):
    """The ray module, connected: to the cluster at RAY_ADDRESS when set, else a local instance."""
    try:
        import ray
    except ImportError as exc:
        raise RayUnavailable("--engine ray needs the ray extra: pip install '.[ray]' (make setup-dev installs it)") from exc
    address = os.environ.get("RAY_ADDRESS")
    if not ray.is_initialized():
        options = {"include_dashboard": False, "log_to_driver": False, "runtime_env": {"env_vars": worker_env()}}
        try:
            # a local instance gets every core, so later calls with more workers still fit
            ray.init(address=address, **options) if address else ray.init(num_cpus=max(workers, os.cpu_count() or 1), **options)
        except Exception as exc:  # connection refused, no /dev/shm, ...
            raise RayUnavailable(f"Ray could not start ({'RAY_ADDRESS=' + address if address else 'local instance'}): {exc}") from exc
    return ray
