"""`make experiments`: the thesis's 8 trainings (4 label methods x with/without depth head), one table.

    python -m training.experiments --data data/default/latest --epochs 3
    python -m training.experiments --data data/smoke/latest --max-steps 2 --backbone resnet18

Each configuration trains as `training/train.py` would, into <out>/<labels>-<depth|nodepth>/;
the comparison goes to <out>/results.md and <out>/results.json (best validation loss,
the per-axis accuracy at that epoch, steps and time).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from training import train

METHODS = ("ds", "ir", "ss", "ec")


def get_args_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", default="data/default/latest", help="dataset version folder (default: %(default)s)")
    p.add_argument("--labels", default=",".join(METHODS), help="comma list of label columns (default: %(default)s)")
    p.add_argument("--backbone", default="efficientnet_b0", help="(default: %(default)s)")
    p.add_argument("--epochs", type=int, default=100, help="per configuration (default: %(default)s)")
    p.add_argument("--max-steps", type=int, default=None, help="per configuration")
    p.add_argument("--batch-size", type=int, default=32)
    p.add_argument("--lr", type=float, default=5e-5)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--device", default="auto")
    p.add_argument("--out", default="runs/experiments", help="(default: %(default)s)")
    return p


def best_row(run_dir: Path) -> dict:
    rows = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]
    return min(rows, key=lambda r: r["val_total"])


def main(argv: list[str] | None = None) -> int:
    args = get_args_parser().parse_args(argv)
    out = Path(args.out)
    results = []
    for labels in [m.strip() for m in args.labels.split(",") if m.strip()]:
        for depth in (True, False):
            name = f"{labels}-{'depth' if depth else 'nodepth'}"
            argv_run = ["--labels", labels, "--data", args.data, "--backbone", args.backbone, "--epochs", str(args.epochs),
                        "--batch-size", str(args.batch_size), "--lr", str(args.lr), "--seed", str(args.seed),
                        "--device", args.device, "--out", str(out), "--name", name, "--no-progress"]
            if args.max_steps:
                argv_run += ["--max-steps", str(args.max_steps)]
            if not depth:
                argv_run.append("--no-depth")
            if (out / name / "last.pt").exists():
                argv_run.append("--resume")  # a rerun continues (or confirms) each configuration
            print(f"== {name}")
            start = time.perf_counter()
            code = train.cli(argv_run)
            if code != 0:
                return code
            best = best_row(out / name)
            results.append({"labels": labels, "depth_head": depth, "best_epoch": best["epoch"], "steps": best["step"],
                            "val_loss": round(best["val_total"], 4), "val_acc_h": round(best["val_acc_h"], 4),
                            "val_acc_v": round(best["val_acc_v"], 4), "seconds": round(time.perf_counter() - start, 1)})
    lines = ["| labels | depth head | best epoch | val loss | val acc h | val acc v | seconds |", "|---|---|---|---|---|---|---|"]
    lines += [f"| {r['labels']} | {'yes' if r['depth_head'] else 'no'} | {r['best_epoch']} | {r['val_loss']:.4f} | "
              f"{100 * r['val_acc_h']:.1f} % | {100 * r['val_acc_v']:.1f} % | {r['seconds']} |" for r in results]
    header = f"Experiment matrix on `{args.data}` ({args.backbone}, epochs ≤ {args.epochs}, max steps {args.max_steps}).\n\n"
    (out / "results.md").write_text(header + "\n".join(lines) + "\n")
    (out / "results.json").write_text(json.dumps({"data": args.data, "backbone": args.backbone, "results": results}, indent=2) + "\n")
    print("\n".join(lines))
    print(f"wrote {out / 'results.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
