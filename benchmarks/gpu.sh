#!/usr/bin/env bash
# The sweep benchmark on an NVIDIA GPU: MuJoCo renders through the NVIDIA EGL driver and the sweep workers embed on
# CUDA (engine.device = "cuda"); the same scenes with the embedding on the CPU beside it. Writes the JSON of
# benchmarks/sweep.py: benchmarks/results/sweep_gpu.json and sweep_gpu_cpu_embed.json. Nothing else needs a GPU.
#
#   bash benchmarks/gpu.sh                      # where `make setup` ran (PY=.venv/bin/python)
#   PY=python3 WHEELS=wheels bash benchmarks/gpu.sh   # a machine with torch but not this project's other packages:
#                                               # installs the wheels carried in wheels/ first (no index), runs from the tree
# On the lent device machines (no network; Python 3.12 with torch): carry wheels of mujoco, dlib-bin, opencv, pyarrow,
# polars, webdataset, tomli-w, trimesh, anny and the two face-recognition-models files they read (docs/benchmarks.md).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
OUT=${OUT:-benchmarks/results}
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader || { echo "gpu.sh: no NVIDIA GPU here (nvidia-smi failed)"; exit 2; }
if [ -n "${WHEELS:-}" ]; then
  "$PY" -m pip install --quiet --no-index --find-links "$WHEELS" "$WHEELS"/*.whl
fi
export MUJOCO_GL=egl PYTHONPATH=${PYTHONPATH:-$PWD}
# the NVIDIA EGL vendor file, where the driver's folder has one and glvnd would not find it on its own
vendor=/usr/local/nvidia/share/glvnd/egl_vendor.d/10_nvidia.json
if [ -z "${__EGL_VENDOR_LIBRARY_FILENAMES:-}" ] && [ -f "$vendor" ]; then export __EGL_VENDOR_LIBRARY_FILENAMES=$vendor; fi
"$PY" -c "import torch; assert torch.cuda.is_available(), 'torch sees no CUDA device'; print('torch', torch.__version__, torch.cuda.get_device_name(0))"
"$PY" -m benchmarks.sweep --set 'engine.device="cuda"' --out "$OUT/sweep_gpu.json" "$@"
"$PY" -m benchmarks.sweep --out "$OUT/sweep_gpu_cpu_embed.json" "$@"
