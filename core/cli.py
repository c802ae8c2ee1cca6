"""The frame of every command line: user errors become one `error:` line and exit status 2.

    from core.cli import run
    def main(argv=None) -> int: ...
    def cli(argv=None) -> int:
        return run(main, argv)
"""

from __future__ import annotations

import sys
from typing import Callable

from core.errors import UserError

USER_ERROR_STATUS = 2
INTERRUPTED_STATUS = 130


def run(main: Callable[[list[str] | None], int], argv: list[str] | None = None, interrupted: str | None = None) -> int:
    """main(argv); a UserError prints `error: <message>` and returns 2, Ctrl-C prints `interrupted` and returns 130."""
    try:
        return main(argv)
    except UserError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return USER_ERROR_STATUS
    except KeyboardInterrupt:
        if interrupted is None:
            raise
        print(f"interrupted: {interrupted}", file=sys.stderr)
        return INTERRUPTED_STATUS
