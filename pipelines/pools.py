"""Local worker processes: spawn, initialise once, map items; a dead worker is an error, not a hang.

    from pipelines.pools import process_map
    for result in process_map(init, (setup,), fn, items, workers=2, ordered=True):
        ...

`multiprocessing.Pool` waits forever for a task whose worker was killed (the OOM killer,
a failing initializer); a ProcessPoolExecutor marks itself broken, which becomes WorkerDied.
Workers are started with `spawn`, so no GL or dlib state is inherited.
"""

from __future__ import annotations

import multiprocessing as mp
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from typing import Callable, Iterable, Iterator


class WorkerDied(RuntimeError):
    """A worker process (local or a Ray actor) ended without finishing its item."""


RESUME_HINT = "rerun the same command to resume (finished work is kept); if it recurs, use fewer workers or check memory"


def process_map(init: Callable, init_args: tuple, fn: Callable, items: Iterable, workers: int, ordered: bool = False) -> Iterator:
    """fn(item) on `workers` spawned processes that each ran init(*init_args); results in input order if `ordered`."""
    with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"), initializer=init, initargs=init_args) as pool:
        futures = [pool.submit(fn, item) for item in items]
        try:
            for future in (futures if ordered else as_completed(futures)):
                yield future.result()
        except BrokenProcessPool as exc:
            raise WorkerDied(f"a worker process died ({exc}); {RESUME_HINT}") from None
        finally:
            for future in futures:
                future.cancel()
