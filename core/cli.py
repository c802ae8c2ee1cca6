"""The frame of every command line: user errors become one `error:` line and exit status 2.

    from core.cli import ArgumentParser, run
    def main(argv=None) -> int: ...
    def cli(argv=None) -> int:
        return run(main, argv)

What `run` turns into one line on stderr:
- a UserError (bad input, a missing prerequisite): `error: <message>`, exit 2;
- an argparse mistake (parsers built with `ArgumentParser` below): `error: <prog>: <message>`, exit 2;
- the machine refusing a path (read-only folder, no permission, disk full): `error: cannot use …`, exit 2;
- Ctrl-C: `interrupted: <what to do>`, exit 130.
Anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import errno
import sys
from typing import Callable

from core.errors import UserError, one_line

USER_ERROR_STATUS = 2
INTERRUPTED_STATUS = 130
# OSError numbers that describe the machine or the user's paths, not a bug
ENVIRONMENT_ERRNOS = {errno.EACCES, errno.EPERM, errno.EROFS, errno.ENOSPC, errno.EDQUOT, errno.ENAMETOOLONG, errno.ENOTDIR,
                      errno.EISDIR}


class ArgumentParser(argparse.ArgumentParser):
    """argparse with one-line errors: a bad flag raises UserError instead of printing usage and exiting."""

    def error(self, message: str):
        raise UserError(f"{self.prog}: {message} (see {self.prog} --help)")


def run(main: Callable[[list[str] | None], int], argv: list[str] | None = None, interrupted: str | None = None) -> int:
    """main(argv); a user error prints one `error:` line and returns 2, Ctrl-C prints one line and returns 130."""
    try:
        return main(argv)
    except UserError as exc:
        print(f"error: {one_line(exc)}", file=sys.stderr)
        return USER_ERROR_STATUS
    except OSError as exc:
        if exc.errno not in ENVIRONMENT_ERRNOS:
            raise
        where = exc.filename or "the output"
        print(f"error: cannot use {where}: {exc.strerror or exc}; pass paths this user may read and write, on a disk with "
              "free space (what was already written is kept)", file=sys.stderr)
        return USER_ERROR_STATUS
    except KeyboardInterrupt:
        print(f"interrupted: {interrupted or 'stopped before the end; finished files are complete, rerun the command'}",
              file=sys.stderr)
        return INTERRUPTED_STATUS
