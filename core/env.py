"""Process environment defaults, set in one place before MuJoCo, OpenMP or torch start.

    import core.env  # noqa: F401  (first import of a command line or a worker)

MuJoCo renders headless with EGL unless MUJOCO_GL says otherwise (osmesa works too);
OpenMP threads do not spin on a shared box. `pipelines/__init__.py` imports this module,
so every module that imports mujoco sees the defaults. Values already in the environment win. Ray workers get the same
values through `DEFAULTS` (their environment is not inherited).
"""

from __future__ import annotations

import os
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
# LP_NUM_THREADS=0: Mesa llvmpipe rasterises in the calling thread: identical pixels, ~20% faster per
# worker than one raster thread (no hand-off per frame); parallelism comes from one worker per core.
DEFAULTS = {"MUJOCO_GL": "egl", "OMP_WAIT_POLICY": "PASSIVE", "LP_NUM_THREADS": "0"}
WORKER_DEFAULTS = {**DEFAULTS, "OMP_NUM_THREADS": "1"}  # one thread per worker process


def set_defaults() -> None:
    for key, value in DEFAULTS.items():
        os.environ.setdefault(key, value)


def worker_env() -> dict[str, str]:
    """The environment defaults a remote worker needs, with this process's own values where set."""
    return {key: os.environ.get(key, value) for key, value in WORKER_DEFAULTS.items()}


set_defaults()
