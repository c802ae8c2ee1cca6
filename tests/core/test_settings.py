"""core.settings: typed settings, and the command-line flags made from their fields."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from core.cli import ArgumentParser
from core.errors import UserError
from core.settings import add_options, from_namespace, option


@dataclass(frozen=True)
class Example:
    data: str = option(help="a required path")
    episodes: int = option(500, "episodes to fly")
    size: tuple[int, int] = option((48, 40), "H W", nargs=2, metavar=("H", "W"))
    rate: float | None = option(None, "a rate", show_default=False)
    start: str = option("center", "where", choices=("center", "any"))
    overrides: list[str] = option([], "repeatable", flag="--set", repeat=True, show_default=False)
    quiet: bool = option(False, "no output")
    internal: int = 3  # no option metadata: not a flag


def parser():
    return add_options(ArgumentParser(prog="example"), Example)


def test_flags_come_from_the_fields_with_their_types_defaults_and_choices():
    settings = from_namespace(Example, parser().parse_args(["--data", "d"]))
    assert settings == Example(data="d")  # the parser's defaults are the fields' defaults: nothing can drift
    settings = from_namespace(Example, parser().parse_args(["--data", "d", "--episodes", "7", "--size", "32", "24", "--rate", "0.5",
                                                            "--start", "any", "--set", "a=1", "--set", "b=2", "--quiet"]))
    assert settings == Example("d", 7, (32, 24), 0.5, "any", ["a=1", "b=2"], True)
    assert isinstance(settings.size, tuple)
    help_text = parser().format_help()
    assert "episodes to fly (default: 500)" in help_text and "--internal" not in help_text and "--set KEY" not in help_text
    assert "a rate (default" not in help_text


@pytest.mark.parametrize("argv, needle", [([], "--data"), (["--data", "d", "--episodes", "x"], "invalid int value"),
                                          (["--data", "d", "--start", "nowhere"], "invalid choice")])
def test_bad_command_lines_are_one_user_error(argv, needle):
    with pytest.raises(UserError, match=needle):
        parser().parse_args(argv)


def test_settings_built_in_code_need_no_command_line():
    first, second = Example(data="d", episodes=3), Example(data="e")
    assert first.episodes == 3 and first.overrides == [] and first.overrides is not second.overrides  # no shared default list
