#!/usr/bin/env bash
# One device call for the gradient issue: the engine on the GPU (the quick scenario, twice: cold and warm), the cost
# of one gradient against the number of free gains (forward against reverse mode), and the estimators' bias,
# variance and cost at GPU batch sizes. Each part has its own time limit; logs and JSON go to $OUT.
#
#   OUT=$OUT bash benchmarks/gpu_gradients.sh
set -u
: "${OUT:?set OUT to the folder for the logs}"
repo=$(pwd)
. benchmarks/device_env.sh || exit 1
export MJX_PUSH_CACHE_DIR=/tmp/gpu_gradients_cache
cd /tmp || exit 1
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader 2>/dev/null | tee "$OUT/card.txt"
filter() { grep --line-buffered -v -E "Failed to import (warp|mujoco_warp)"; }
for r in cold warm; do
  /usr/bin/time -f "%e s wall" timeout 150 python -m mjx_push.cli run "$repo/scenes/examples/quick_push.yaml" \
    --out "$OUT/quick_$r" --no-progress 2>&1 | filter | tee "$OUT/quick_$r.log"
done
timeout "${GRAD_S:-300}" python "$repo/benchmarks/gradient_cost.py" --batch "${GRAD_BATCH:-256}" \
  --moves "${GRAD_MOVES:-40}" --gains 1 2 4 8 16 28 --checkpoint-steps --out "$OUT/gradient_cost_gpu.json" 2>&1 \
  | filter | tee "$OUT/gradient_cost.log"
timeout "${EST_S:-200}" python "$repo/benchmarks/estimator_compare.py" --batch ${EST_BATCH:-64 256} --batches 3 \
  --moves "${EST_MOVES:-40}" --ref-samples 2 --chunk 1024 --out "$OUT/estimator_compare_gpu.json" 2>&1 \
  | filter | tee "$OUT/estimator_compare.log"
echo "done"
