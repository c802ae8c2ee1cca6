"""Dataset sweeps: assets, simulation and face layers, and the orchestration above them.

Importing the package sets the process defaults (MUJOCO_GL=egl, ...) before any of its
modules imports mujoco.
"""

import core.env  # noqa: F401
