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
