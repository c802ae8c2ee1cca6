"""The one base of every error a user can fix.

    from core.errors import UserError
    class ConfigError(UserError, ValueError): ...

Every command line catches exactly `UserError` (core.cli.run): one `error:` line on
stderr and exit status 2. Anything else is a bug and keeps its traceback.
"""

from __future__ import annotations


class UserError(Exception):
    """Bad input or a missing prerequisite; the message names the thing at fault and the fix."""


class ArgumentError(UserError, ValueError):
    """A command-line value is out of range or does not fit this machine."""


def one_line(exc: BaseException) -> str:
    """The message of `exc` on one line.

    An error re-raised from a torch DataLoader worker carries the worker's traceback
    ("Caught X in DataLoader worker process 0. Original Traceback ..."): its last line,
    the original message, is kept. Other multi-line messages are joined with "; ".
    """
    text = str(exc)
    if "Original Traceback" in text:
        last = [line for line in text.splitlines() if line.strip()][-1]
        head, _, message = last.partition(": ")
        text = message if message and " " not in head else last
    return "; ".join(line.strip() for line in text.splitlines() if line.strip())
