"""Docs that cannot lie: what README.md and docs/*.md name is checked against the code.

Read from the code spans of every doc (fenced blocks and `inline` code):
- every `activeface-*` command exists (pyproject.toml's entry points), and each `--flag` written after
  it on that line is an option of its parser (subcommands included); the same for `python -m <module>`
  and `python <path>.py`;
- every `make <target>` is a rule of the Makefile;
- every repository path (`training/trial/fit.py`, `configs/policy.toml`, ...) exists, and every dotted
  name of a project module (`training.trial.targets.best_by_left`) imports;
and every decimal number of the README appears in the sources it quotes (docs/*.md and
benchmarks/results/*.json). The last test plants one false claim of each kind and sees each caught.
"""

from __future__ import annotations

import argparse
import importlib
import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ["README.md"] + sorted(str(p.relative_to(ROOT)) for p in (ROOT / "docs").glob("*.md"))
PACKAGES = ("core", "schemas", "pipelines", "labelers", "datacards", "training", "benchmarks")
FOLDERS = PACKAGES + ("tests", "configs", "docs", "scripts")
PATH = re.compile(r"(?<![\w./~-])((?:" + "|".join(FOLDERS) + r")/[\w./-]*)")
DOTTED = re.compile(r"^(?:" + "|".join(PACKAGES) + r")(?:\.\w+)+$")
FLAG = re.compile(r"(?<![\w-])(--[a-z][a-z0-9-]*)")
COMMAND = re.compile(r"(activeface-[a-z]+|python -m [\w.]+|python [\w/]+\.py)")
NUMBER = re.compile(r"(?<![\w.])(\d+\.\d+)(?![\w.])")


def code_fragments(text: str) -> list[str]:
    """The lines of fenced blocks (comments after ` #` cut off) and every `inline` code span."""
    out, fenced = [], False
    for line in text.splitlines():
        if line.strip().startswith("```"):
            fenced = not fenced
        elif fenced:
            out.append(line.split(" #")[0])
        else:
            out += re.findall(r"`([^`]+)`", line)
    return out


def entry_points(root: Path) -> dict[str, str]:
    text = (root / "pyproject.toml").read_text()
    return dict(re.findall(r'^(activeface-[a-z]+) = "([\w.]+):\w+"', text, re.M))


def options(parser: argparse.ArgumentParser) -> set[str]:
    """Every option string of a parser and of its subcommands' parsers."""
    out = set()
    for action in parser._actions:
        out |= set(action.option_strings)
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                out |= options(sub)
    return out


def command_module(command: str, commands: dict[str, str]) -> str | None:
    if command.startswith("activeface-"):
        return commands.get(command)
    if command.startswith("python -m "):
        name = command.split()[-1]
        return name + ".__main__" if (ROOT / name.replace(".", "/") / "__main__.py").is_file() else name
    return command.split()[-1][:-3].replace("/", ".")


def resolves(dotted: str) -> bool:
    """Whether a dotted name is a project module, or an attribute chain of one."""
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        for name in parts[cut:]:
            if not hasattr(obj, name):
                return False
            obj = getattr(obj, name)
        return True
    return False


def problems(text: str, root: Path = ROOT) -> list[str]:
    """What a doc's code spans name that the code does not have, one line each."""
    commands = entry_points(root)
    targets = set(re.findall(r"^([A-Za-z0-9_-]+):", (root / "Makefile").read_text(), re.M))
    parsers: dict[str, set[str]] = {}
    found = []
    for line in code_fragments(text):
        calls = list(COMMAND.finditer(line))
        for i, call in enumerate(calls):
            command = call.group(1)
            module = command_module(command, commands)
            if module is None:
                found.append(f"command {command!r} is no entry point of pyproject.toml")
                continue
            if module not in parsers:
                try:
                    parsers[module] = options(importlib.import_module(module).get_args_parser())
                except (ImportError, AttributeError) as exc:
                    found.append(f"{command!r}: its module {module} has no get_args_parser ({exc})")
                    parsers[module] = set()
                    continue
            rest = line[call.end():calls[i + 1].start() if i + 1 < len(calls) else len(line)]
            rest = re.split(r"[|;]|&&", rest)[0]
            found += [f"{command} has no option {flag}" for flag in FLAG.findall(rest) if parsers[module] and flag not in parsers[module]]
        found += [f"make target {t!r} is not in the Makefile" for t in re.findall(r"(?<![\w-])make\s+([a-z][a-z0-9-]*)", line)
                  if t not in targets]
        for path in PATH.findall(line):
            path = re.sub(r":\d+(-\d+)?$", "", path.rstrip(".,:;)"))
            if not any(c in path for c in "<…*{$") and not (root / path).exists():
                found.append(f"path {path} does not exist")
        found += [f"name {line.strip()} does not import" for _ in [0] if DOTTED.match(line.strip()) and not resolves(line.strip())]
    return found


def json_numbers(root: Path) -> list[float]:
    out: list[float] = []

    def walk(value):
        if isinstance(value, dict):
            for v in value.values():
                walk(v)
        elif isinstance(value, list):
            for v in value:
                walk(v)
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            out.append(float(value))

    for path in sorted((root / "benchmarks" / "results").glob("*.json")):
        walk(json.loads(path.read_text()))
    return out


def unsourced_numbers(readme: str, root: Path = ROOT) -> list[str]:
    """README decimals found in none of docs/*.md and none of benchmarks/results/*.json (rounded, or as a percent)."""
    quoted = set(NUMBER.findall("\n".join(p.read_text() for p in sorted((root / "docs").glob("*.md")))))
    measured = json_numbers(root)
    out = []
    for match in NUMBER.finditer(readme):
        text = match.group(1)
        places, value = len(text.split(".")[1]), float(text)
        if text in quoted or any(round(v, places) == value or round(100 * v, places) == value for v in measured):
            continue
        line = readme[:match.start()].count("\n") + 1
        out.append(f"README.md:{line}: {text} is in no docs/*.md and no benchmarks/results/*.json")
    return out


@pytest.mark.parametrize("doc", DOCS)
def test_what_the_docs_name_exists(doc):
    assert problems((ROOT / doc).read_text()) == []


def test_the_readme_s_numbers_agree_with_their_sources():
    assert unsourced_numbers((ROOT / "README.md").read_text()) == []


def test_a_planted_false_claim_of_each_kind_fails():
    readme = (ROOT / "README.md").read_text()
    planted = {
        "flag": "`activeface-eval --checkpoint x --no-such-flag`",
        "path": "`training/trial/no_such_module.py`",
        "target": "`make no-such-target`",
        "command": "`activeface-nothing --out x`",
        "name": "`training.trial.targets.no_such_function`",
    }
    for kind, claim in planted.items():
        found = problems(readme + "\n" + claim + "\n")
        assert len(found) == 1, (kind, found)
    assert problems("```bash\nactiveface-trial --data d --out o   # --not-a-flag in a comment is prose\n```") == []
    first = NUMBER.search(readme).group(1)
    assert unsourced_numbers(readme) == [] and first
    false = readme + "\nThe policy ends at 97.31 %.\n"  # a number no source has
    assert [p.split(": ", 1)[1] for p in unsourced_numbers(false)] == ["97.31 is in no docs/*.md and no benchmarks/results/*.json"]
