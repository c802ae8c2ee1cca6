#!/bin/bash
# The lost-face measurement of issue 15 (README, "Crops of undetected cells"): sweep a version that
# stores undetected crops, label ec and ec_lost, train both with the CPU recipe (3 epochs), replay
# both, and fly both live from the centre as drawn (--start any) on the same 100 episodes.
#   bash scripts/lost_faces.sh [OUT=/tmp/lost-data] [RUNS=/tmp/lost-runs]
# Every stage skips what is already done; rerun to resume. Outputs stay outside the repository.
set -euo pipefail
cd "$(dirname "$0")/.."
export MUJOCO_GL="${MUJOCO_GL:-egl}" OMP_WAIT_POLICY="${OMP_WAIT_POLICY:-PASSIVE}"
OUT="${OUT:-/tmp/lost-data}" RUNS="${RUNS:-/tmp/lost-runs}" PY="${PY:-.venv/bin/python}"
V=$($PY -m pipelines.cli --config configs/policy.toml --out "$OUT" --workers 2 --no-progress \
      --set splits.train_scenes=120 --set splits.val_scenes=30 --set face.undetected_crops=true | tail -1)
$PY -m labelers.cli --data "$V" --method ec --spec configs/labels/ec_lost.toml --no-figures
for L in ec ec_lost; do
  if [ ! -f "$RUNS/$L/done" ]; then
    rm -rf "${RUNS:?}/$L"
    $PY -m training.train --labels $L --name $L --data "$V" --out "$RUNS" --backbone mobilenet_v3_small --no-depth \
        --input-size 80 64 --batch-size 64 --lr 1e-3 --schedule cosine --epochs 3 --patience 5 --select replay --workers 1 --no-progress
    touch "$RUNS/$L/done"
  fi
  $PY -m training.replay --checkpoint "$RUNS/$L/best.pt" --policies stay,grid-oracle,model --out "$RUNS/$L/replay" --no-progress
done
$PY -m training.evaluate --checkpoint "$RUNS/ec/best.pt" --start any --episodes 100 --steps 10 --policies stay,oracle,model \
    --workers 2 --out "$RUNS/ec/live" --no-progress
$PY -m training.evaluate --checkpoint "$RUNS/ec_lost/best.pt" --start any --episodes 100 --steps 10 --policies model \
    --workers 2 --out "$RUNS/ec_lost/live" --no-progress  # same seed, same episodes: compare with the run above
