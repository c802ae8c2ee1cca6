"""What `activeface-dataset` is told, as one typed value; its flags are made from these fields (core.settings).

    from pipelines.settings import DatasetSettings
    settings = DatasetSettings(config="configs/smoke.toml", out="/tmp/data", overrides=["grid.cols=6"])
"""

from __future__ import annotations

from dataclasses import dataclass

from core.engines import ENGINES
from core.settings import option


@dataclass(frozen=True)
class DatasetSettings:
    config: str = option("configs/default.toml", "sweep config TOML")
    out: str | None = option(None, "output root; the version goes to <out>/<dataset.name>/<version> (default: output.root of "
                             "the config, 'data')", show_default=False)
    workers: int | None = option(None, "worker processes, one scene each (default: engine.workers of the config)", show_default=False)
    engine: str | None = option(None, "local process pool or Ray actors (default: engine.kind of the config)", choices=tuple(ENGINES),
                                show_default=False)
    humans: str | None = option(None, "human pack folder (default: assets.humans, $ACTIVEFACE_HUMANS, ../shared/assets/humans)",
                                show_default=False)
    overrides: list[str] = option([], "override any config key, e.g. --set grid.cols=6 (repeatable)", flag="--set",
                                  metavar="KEY=VALUE", repeat=True, show_default=False)
    no_progress: bool = option(False, "no progress bars (logs only)")
