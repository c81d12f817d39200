#!/usr/bin/env bash
# Issue #7, convex: sweeps variants of gains/banded_convex.yaml on Experiment 2's convex cells (corner placements,
# 150 trials a variant), picks the best (gain_sweep.py --merge --best convex) and checks it held out against
# Gains.paper() on cpu_convex_banded_heldout_fresh.yaml's 270 face-placed trials (then, with time left, on
# cpu_convex_banded_heldout.yaml's 90). On an H100 (2026-12-22) the sweep took 340 s and the 270-trial job 443 s,
# more than one device call (END: seconds from start to stop by), so it runs as two calls on the same warm machine;
# RESUME=1 skips starting the sweep and collects the one already running (or finished):
#   . benchmarks/device_env.sh || exit 1; OUT=$OUT bash benchmarks/convex_sweep_heldout_gpu.sh   # carry [".whl"]
#   . benchmarks/device_env.sh || exit 1; RESUME=1 END=590 OUT=$OUT bash benchmarks/convex_sweep_heldout_gpu.sh
# A held-out job starts only with HELDOUT_MIN_S (default 300) seconds left. A CPU dry run of the plumbing (one
# object, one trial a cell, no held-out job; ~5 min):
#   OUT=/tmp/o SWEEP_TRIALS=1 SWEEP_OBJECTS=red_square END=60 bash benchmarks/convex_sweep_heldout_gpu.sh
set -u
T0=$(date +%s); END=${END:-580}
B=align_ki=0.03,align_int_band=15,align_kd=1.2
nvidia-smi --query-gpu=name --format=csv,noheader 2>/dev/null
[ -n "${RESUME:-}" ] || SWEEP_ARGS="--experiment exp2 --surfaces convex --trials ${SWEEP_TRIALS:-10} --seed 5 --variant paper: --variant b:$B \
--variant b_kp025:$B,align_kp=0.25 --variant b_kp015:$B,align_kp=0.15 --variant b_ki025:$B,align_ki=0.025 \
--variant b_ki035:$B,align_ki=0.035 --variant b_kd10:$B,align_kd=1.0 --variant b_kd14:$B,align_kd=1.4 \
--variant b_ki02:$B,align_ki=0.02 --variant c:align_ki=0.02,align_int_band=15,align_kd=0.8 \
--variant b_clip8:$B,align_clip=8" bash benchmarks/device_pipeline.sh start sweep
OUT=$OUT bash benchmarks/device_pipeline.sh collect "${SWEEP_WAIT:-420}"
python benchmarks/gain_sweep.py --merge /tmp/pipe/col/sweep/all/gain_sweep.json --out /tmp/best --best convex 2>&1 \
  | grep -v "import warp\|import mujoco_warp"
mkdir -p /tmp/best; cp -r /tmp/best "$OUT/best"
[ -f /tmp/best/best_convex.json ] || { echo "no sweep winner (the sweep did not finish)"; exit 1; }
for held in cpu_convex_banded_heldout_fresh cpu_convex_banded_heldout; do
  printf "extends: $PWD/tuning/examples/$held.yaml\nname: gpu_best_$held\nbase_gains: /tmp/best/best_convex.json\npool_slots: 0\nchunk: 128\nfast_compile: false\n" > /tmp/best/$held.yaml
  left=$(( END - ($(date +%s) - T0) )); echo "== $held: ${left} s left"
  [ "$left" -gt "${HELDOUT_MIN_S:-300}" ] || break
  PYTHONSAFEPATH=1 timeout "$left" python -m mjx_push.cli tune /tmp/best/$held.yaml --out /tmp/ho_$held --no-progress 2>&1 \
    | grep -v "import warp\|import mujoco_warp" | tail -4
  tar czf "$OUT/ho_$held.tgz" -C /tmp "ho_$held"; cp "/tmp/ho_$held/report.md" "$OUT/ho_$held.md" 2>/dev/null
done
ls "$OUT"
