"""What `activeface-labels` is told, as one typed value; its flags are made from these fields (core.settings).

    from labelers.settings import LabelSettings
    settings = LabelSettings(data="data/smoke/latest", method="ds,ec")   # labelers.cli.execute(settings)
"""

from __future__ import annotations

from dataclasses import dataclass

from core.settings import option


@dataclass(frozen=True)
class LabelSettings:
    data: str = option("data/default/latest", "dataset version folder")
    method: str | None = option(None, "'all' or a comma list of built-in methods: ds, ir, ss, ec, plan (default: all unless "
                                "--spec is given)", show_default=False)
    spec: list[str] = option([], "a user-defined label spec file; adds a column named by its `name` (repeatable)",
                             metavar="TOML", repeat=True, show_default=False)
    check: bool = option(False, "only report stale or missing columns; exit 1 if any")
    no_figures: bool = option(False, "skip the PNG figures")
