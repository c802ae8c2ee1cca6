"""What each `activeface-card` subcommand is told, as one typed value; its flags are made from these fields (core.settings).

    from datacards.settings import CardSettings
    settings = CardSettings(data="data/smoke/latest", viewer_scenes=0)   # datacards.cli.execute(settings)
"""

from __future__ import annotations

from dataclasses import dataclass

from core.settings import option

DATA_HELP = "dataset version folder"


@dataclass(frozen=True)
class CardSettings:
    data: str = option("data/default/latest", DATA_HELP)
    no_figures: bool = option(False, "keep existing figures, do not redraw")
    check: bool = option(False, "only check the existing card against the rules")
    viewer_scenes: int = option(24, "scenes per split that get a page in the viewer (viewer/index.html); 0: no viewer", metavar="N")


@dataclass(frozen=True)
class VerifySettings:
    data: str = option("data/default/latest", DATA_HELP)


@dataclass(frozen=True)
class VersionsSettings:
    root: str = option("data", "output root")
    name: str | None = option(None, "only this dataset name", show_default=False)


@dataclass(frozen=True)
class DiffSettings:
    a: str = option(help="the older version folder", positional=True)
    b: str = option(help="the newer version folder", positional=True)


@dataclass(frozen=True)
class PublishSettings:
    data: str = option("data/default/latest", DATA_HELP)
    dist: str = option("dist", "export root")
    push: str | None = option(None, "upload to this hub dataset repo (needs network and a token)", metavar="REPO_ID", show_default=False)
    research_only: bool = option(False, "push a version whose humans are research-only (the thesis pack) anyway")


@dataclass(frozen=True)
class RerunSettings:
    data: str = option("data/default/latest", DATA_HELP)
    out: str | None = option(None, "the .rrd to write (default: <version>/scenes.rrd beside the card)", show_default=False)
    scenes: int = option(24, "scenes per split in the recording (the first in scene order)", metavar="N")
