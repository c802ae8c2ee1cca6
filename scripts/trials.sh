#!/bin/bash
# Issue 31's trial matrix on one version (README, "Where the policy stands"; docs/results.md):
# inputs (RGB vs RGB-D), targets (9 move values vs the exact first move vs per-axis exact plan labels),
# on-policy iterations, seeds, and the lost-face model; every trial adds its rows to $RUNS/matrix.md.
#   bash scripts/trials.sh DATA=/data/policy/latest RUNS=/tmp/trials [STAGE=targets|seeds|lost|all]
# Finished trials (a trial.json in their folder) are skipped: rerun to resume. Outputs stay outside the repository.
set -euo pipefail
cd "$(dirname "$0")/.."
for arg in "$@"; do export "${arg?}"; done
export MUJOCO_GL="${MUJOCO_GL:-egl}" OMP_WAIT_POLICY="${OMP_WAIT_POLICY:-PASSIVE}"
: "${DATA:?pass DATA=<version dir>}"
RUNS="${RUNS:-/tmp/trials}" PY="${PY:-.venv/bin/python}" STAGE="${STAGE:-all}"

trial() {  # trial <name> <options...>
  local name=$1; shift
  if [ ! -f "$RUNS/$name/trial.json" ]; then
    $PY -m training.trial --data "$DATA" --out "$RUNS/$name" --matrix "$RUNS/matrix" --no-progress "$@"
  fi
}

if [ "$STAGE" = targets ] || [ "$STAGE" = all ]; then
  trial rgbd-value-s0 --inputs rgb,depth --target value
  trial rgb-value-s0 --inputs rgb --target value
  trial rgbd-move-s0 --inputs rgb,depth --target move
  trial rgbd-axes-s0 --inputs rgb,depth --target axes
fi
if [ "$STAGE" = seeds ] || [ "$STAGE" = all ]; then
  trial rgbd-value-dagger-s0 --inputs rgb,depth --target value --dagger 3 --dagger-epochs 1
  trial rgbd-value-s1 --inputs rgb,depth --target value --seed 1
  trial rgbd-value-s2 --inputs rgb,depth --target value --seed 2
fi
if [ "$STAGE" = lost ] || [ "$STAGE" = all ]; then
  trial rgbd-value-lost-s0 --inputs rgb,depth --target value --lost
fi
