"""core.cli: the command-line frame every entry point runs through."""

from __future__ import annotations

import pytest

from core.cli import run
from core.errors import UserError


class Bad(UserError):
    def __init__(self, message: str, key: str | None = None):
        super().__init__(message)
        self.key = key


def test_the_cli_frame_turns_user_errors_into_one_line_and_status_2(capsys):
    def failing(argv):
        raise Bad("config key 'x': value 1 is invalid")

    def interrupted(argv):
        raise KeyboardInterrupt

    assert run(lambda argv: 0) == 0
    assert run(failing) == 2
    assert capsys.readouterr().err == "error: config key 'x': value 1 is invalid\n"
    assert run(interrupted, interrupted="rerun to resume") == 130
    assert "interrupted: rerun to resume" in capsys.readouterr().err
    with pytest.raises(ZeroDivisionError):  # a bug keeps its traceback
        run(lambda argv: 1 / 0)
