#!/bin/bash
# Issue 31's trial matrix on one version (README, "Where the policy stands"; docs/results.md):
# inputs (RGB vs RGB-D), targets (9 move values vs the exact first move vs per-axis exact plan labels),
# on-policy iterations, seeds, the moves left as an input (the winner), and the lost-face model; every trial adds its
# rows to $RUNS/matrix.md.
#   bash scripts/trials.sh DATA=/data/policy/latest RUNS=/tmp/trials [STAGE=targets|features|seeds|left|margin|memory|lost|live|all]
# STAGE=live flies the baselines once and LIVE_TRIALS (default: the winner's 3 seeds) on the same 300 episodes, then
# pairs them (activeface-compare) into live-<start>/compare[-<SEEDS_NAME>] with agreement.md there (replay's difference
# from parallax beside each live interval); LIVE_START=any flies from the centre as drawn (the lost-face model), LIVE_START=cell from the recorded centre
# cells replay's centre walks start from; LIVE_SEED=N flies 300 other episodes (activeface-eval --seed N) into live-<start>-seedN.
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
  trial rgbd-rank-s0 --inputs rgb,depth --target rank
fi
if [ "$STAGE" = features ] || [ "$STAGE" = all ]; then
  trial rgbd-feat-move-s0 --inputs rgb,depth,cell --target move
fi
if [ "$STAGE" = seeds ] || [ "$STAGE" = all ]; then
  trial rgbd-feat-move-s1 --inputs rgb,depth,cell --target move --seed 1
  trial rgbd-feat-move-s2 --inputs rgb,depth,cell --target move --seed 2
  trial rgbd-feat-move-dagger-s0 --inputs rgb,depth,cell --target move --dagger 3 --dagger-epochs 1
  trial rgbd-feat-move-e6-s0 --inputs rgb,depth,cell --target move --epochs 6
fi
if [ "$STAGE" = left ] || [ "$STAGE" = all ]; then
  for seed in 0 1 2; do
    trial rgbd-feat-left-move-s$seed --inputs rgb,depth,cell,left --target move --seed $seed
  done
fi
if [ "$STAGE" = margin ]; then  # opt-in: the last move's stay margin tuned on 60 held-out train scenes (fly with LIVE_TRIALS)
  for seed in 0 1 2; do
    trial rgbd-feat-left-move-h60-s$seed --inputs rgb,depth,cell,left --target move --seed $seed --last-margin --margin-holdout 60
  done
fi
if [ "$STAGE" = memory ]; then  # opt-in: the margin recipe flying with a memory of lost faces (--avoid-lost)
  for seed in 0 1 2; do
    trial rgbd-feat-left-move-h60-mem-s$seed --inputs rgb,depth,cell,left --target move --seed $seed --last-margin --margin-holdout 60 \
        --avoid-lost
  done
fi
if [ "$STAGE" = lost ] || [ "$STAGE" = all ]; then
  trial rgbd-feat-move-lost-s0 --inputs rgb,depth,cell --target move --lost
  trial rgbd-feat-left-move-lost-s0 --inputs rgb,depth,cell,left --target move --lost
fi
if [ "$STAGE" = live ]; then
  START="${LIVE_START:-center}" EPISODES="${EPISODES:-300}" SEED="${LIVE_SEED:-0}"  # LIVE_SEED: other episodes, own folder
  LIVE="$RUNS/live-$START$([ "$SEED" = 0 ] || echo "-seed$SEED")"
  LIVE_TRIALS="${LIVE_TRIALS:-rgbd-feat-left-move-s0 rgbd-feat-left-move-s1 rgbd-feat-left-move-s2}"
  first=$(echo $LIVE_TRIALS | cut -d' ' -f1)
  base="$LIVE/baselines"
  [ -f "$base/summary.json" ] || $PY -m training.evaluate --checkpoint "$RUNS/$first/trial.pt" --policies stay,oracle,parallax,parallax-memory \
      --episodes "$EPISODES" --steps 10 --start "$START" --seed "$SEED" --workers 2 --out "$base" --no-progress
  sources=("$base")
  for name in $LIVE_TRIALS; do
    [ -f "$LIVE/$name/summary.json" ] || $PY -m training.evaluate --checkpoint "$RUNS/$name/trial.pt" --policies model \
        --episodes "$EPISODES" --steps 10 --start "$START" --seed "$SEED" --workers 2 --out "$LIVE/$name" --no-progress
    sources+=("$name=$LIVE/$name:model")
  done
  seeds=()
  [ "$(echo $LIVE_TRIALS | wc -w)" -ge 2 ] && seeds=(--seeds "${SEEDS_NAME:-model}=$(echo $LIVE_TRIALS | tr ' ' ',')")
  compare="$LIVE/compare${SEEDS_NAME:+-$SEEDS_NAME}"  # one per set of seeds flown
  $PY -m training.compare "${sources[@]}" "${seeds[@]}" --out "$compare"
  # does replay predict live? each policy's replay difference from parallax beside its live interval
  $PY -c 'import sys; from pathlib import Path; from training.trial.matrix import write_agreement
runs, start, names = Path(sys.argv[1]), sys.argv[2], sys.argv[3].split()
compare = Path(sys.argv[4])
print(write_agreement(compare, {n: runs / n for n in names}, compare / "agreement.md"))' \
    "$RUNS" "$START" "$LIVE_TRIALS" "$compare"
fi
