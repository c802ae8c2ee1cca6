"""Command-line start-up: wall time of `<entry point> --help` for every [project.scripts] entry, cold.

    python -m benchmarks.cli                 # writes benchmarks/results/cli.json
    python -m benchmarks.cli --before /tmp/old      # also time `python -m <module> --help` of an older checkout

Each run is a fresh interpreter (what a user waits for), the median of `--repeats`; the
heavy libraries each command imports only after parsing (torch, mujoco, OpenCV, ...) are
timed alone beside it, to show what `--help` no longer pays.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
import tomllib
from pathlib import Path

from benchmarks.results import RESULTS, write_result

REPO = Path(__file__).resolve().parent.parent
LIBRARIES = ("torch", "torchvision", "mujoco", "cv2", "webdataset", "matplotlib.pyplot", "dlib", "pyarrow", "numpy")


def seconds(code: str, repeats: int, cwd: Path = REPO) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], cwd=cwd, check=True, capture_output=True,
                       env={"PATH": "/usr/bin:/bin", "PYTHONPATH": str(cwd), "MUJOCO_GL": "egl"})
        times.append(time.perf_counter() - start)
    return round(statistics.median(times), 3)


def get_args_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--before", type=Path, help="an older checkout: time its command-line modules' --help beside")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = get_args_parser()
    args = parser.parse_args(argv)
    scripts = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["scripts"]
    interpreter = seconds("pass", args.repeats)
    helps = {}
    for name, target in sorted(scripts.items()):
        module, function = target.split(":")
        helps[name] = seconds(f"import sys\nfrom {module} import {function}\ntry:\n    {function}(['--help'])\nexcept SystemExit:\n    pass",
                              args.repeats)
        print(f"{name:24s} --help {helps[name]:.3f} s")
    before = {}
    if args.before:  # every module of the old checkout that runs as a script
        for path in sorted(args.before.glob("[a-z]*/**/*.py")):
            if 'if __name__ == "__main__"' in path.read_text() and path.parts[len(args.before.parts)] != "benchmarks":
                module = ".".join(path.relative_to(args.before).with_suffix("").parts)
                before[module] = seconds(f"import runpy, sys\nsys.argv = ['{module}', '--help']\ntry:\n"
                                         f"    runpy.run_module('{module}', run_name='__main__')\nexcept SystemExit:\n    pass",
                                         args.repeats, args.before)
                print(f"before: {module:24s} --help {before[module]:.3f} s")
    imports = {lib: seconds(f"import {lib}", args.repeats) for lib in LIBRARIES}
    result = {"repeats": args.repeats, "python_start_s": interpreter, "help_s": helps, "slowest_help_s": max(helps.values()),
              "goal_s": 1.0, "met": max(helps.values()) < 1.0, "library_import_s": imports}
    if before:
        result.update(before_checkout=str(args.before), before_help_s=before, before_slowest_help_s=max(before.values()),
                      slowest_ratio=round(max(before.values()) / max(helps.values()), 1))
    print(f"slowest --help {result['slowest_help_s']:.3f} s (goal < 1 s); python alone {interpreter:.3f} s; "
          f"torch alone {imports['torch']:.3f} s")
    write_result(result, RESULTS / "cli.json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
