#!/usr/bin/env bash
# The GPU benchmark set in one call, inside a time limit, writing into $OUT:
#   bench_results.json (every script's JSON combined, plus the derived ratios), log.txt,
#   throughput.png, trials.png, memory.png, speed_tuning.png (those whose data exist).
#
#   . benchmarks/device_env.sh || exit 1; bash benchmarks/run_all_gpu.sh [main|tuning|extra|pool|cnn|all]
#
# main   (default, ~9.5 min on an H100, TOTAL_S=570): raw mjx.step vs batch, the C MuJoCo + NumPy baseline on every
#        core with the MJX accuracy run, real trials/s of the refilling pool against the fixed batch
#        (pool_throughput.py), closed loop (oracle and CNN) vs batch, memory per trial (what is left of the call).
# tuning (~8 min): MJX speed settings with their accuracy against the most accurate one (SPEED_N, SPEED_DISTINCT,
#        SPEED_SETTINGS, SPEED_BUDGET: batch, distinct trials, settings in order, seconds for the script).
# extra  (~8 min): cold/warm wall times of `mjx-push run` (persistent compilation cache; SKIP_CLI=1 skips them), the
#        largest-batch bisection on the card (MEM_PROBES, MEM_BUDGET), run-to-run determinism with and without
#        --xla_gpu_deterministic_ops (DET=0 skips it, DET_N trials), one XLA-flags variant (XLA_VARIANT=0 skips it).
# pool   (~8 min) the pool against the fixed batch at 16384 slots, then the C MuJoCo baseline alone (POOL_N, POOL_WIDTH).
# cnn    (~6 min) the CNN in the loop on both sides: MJX at 16384 (network 1024 images at a time) against C MuJoCo
#        with the same CNN on one CPU core a worker (plus the oracle baseline, so both ratios come from one host).
# all    everything, for a call with ~24 min (TOTAL_S=1460).
# Every script has a budget (it skips what would not fit and says so); TOTAL_S caps the whole call.
# QUICK=1 adds --quick to every script: a dry run of the plumbing on a CPU.
set -u
PART=${1:-main}
case "$PART" in main|tuning|extra|pool|cnn|all) ;;
  *) echo "run_all_gpu.sh: part '$PART' unknown; one of main, tuning, extra, pool, cnn, all" >&2; exit 2 ;;
esac
OUT=${OUT:-/tmp/bench_out}
TOTAL_S=${TOTAL_S:-$([ "$PART" = all ] && echo 1530 || echo 570)}
mkdir -p "$OUT"
W=/tmp/bench_work
mkdir -p "$W"
export MJX_PUSH_CACHE_DIR=${MJX_PUSH_CACHE_DIR:-/tmp/mjx_push_cache}
export PYTHONUNBUFFERED=1
LOG="$OUT/log.txt"
T0=$(date +%s)
left() { echo $(( TOTAL_S - ($(date +%s) - T0) )); }
# run NAME BUDGET_S CMD...: the script gets min(BUDGET_S, what is left - 25 s) as --budget-s and a hard stop 40 s later.
run() {
  local name=$1 want=$2; shift 2
  local l; l=$(left)
  local b=$(( want < l - 25 ? want : l - 25 ))
  if [ "$b" -lt 20 ]; then echo "== $name: skipped, $l s left" | tee -a "$LOG"; return; fi
  echo "== $name (budget ${b} s, $(left) s left in the call): $*" | tee -a "$LOG"
  timeout -k 5 $(( b + 40 )) "$@" --budget-s "$b" ${QUICK:+--quick} 2>&1 | grep -v -E "Failed to import (warp|mujoco_warp)" | tee -a "$LOG"
  echo "== $name: rc ${PIPESTATUS[0]}, $(( $(date +%s) - T0 )) s into the call" | tee -a "$LOG"
  # every script's JSON so far, as one file (a call cut short by the device's limit still returns them)
  (cd "$W" && tar czf "$OUT/json_so_far.tgz.part" ./*.json 2>/dev/null && mv "$OUT/json_so_far.tgz.part" "$OUT/json_so_far.tgz")
}
{ echo "== run_all_gpu.sh $PART, $(date -Is)"; nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader 2>/dev/null;
  nproc; python -c "import jax; print('jax', jax.__version__, jax.devices())"; } 2>&1 | tee -a "$LOG"

if [ "$PART" = main ] || [ "$PART" = all ]; then
  run step_throughput 100 python benchmarks/step_throughput.py --sizes 16384 65536 4096 256 1 1024 16 --moves 3 --reps 2 \
      --out "$W/step.json"
fi
if [ "$PART" = main ] || [ "$PART" = all ]; then
  # The C MuJoCo baseline (with MJX's accuracy on the same 64 trials), then real trials/s of the pool against it:
  # 8192 Experiment 1 trials (256 drawn, tiled) through 2048 slots, against the fixed batch of 2048 (timed on 5
  # moves); both before the longer closed-loop sweep.
  run c_mujoco_baseline 120 python benchmarks/c_mujoco_baseline.py --n 64 --max-moves 300 --out "$W/cbase.json"
  run pool_throughput 200 python benchmarks/pool_throughput.py --n "${POOL_N:-8192}" --distinct 256 \
      --width "${POOL_WIDTH:-2048}" --max-moves 300 --batch-moves 5 --out "$W/pool.json"
fi
if [ "$PART" = pool ]; then
  # The pool first, at the closed loop's largest batch: 32768 trials (64 drawn, tiled: set-up ~13 s) through 16384
  # slots against the fixed batch of 16384. On an H100 (2026-12-14) the fixed side took 20 s to compile and 7 s for
  # its 5 moves (372 s scaled to 300), so the pool side needs ~250 s; then C MuJoCo alone (--no-mjx, ~30 s).
  run pool_throughput 420 python benchmarks/pool_throughput.py --n "${POOL_N:-32768}" --distinct 64 \
      --width "${POOL_WIDTH:-16384}" --max-moves 300 --batch-moves 5 --out "$W/pool.json"
  run c_mujoco_baseline 90 python benchmarks/c_mujoco_baseline.py --n 64 --max-moves 300 --no-mjx --out "$W/cbase.json"
fi
if [ "$PART" = cnn ]; then
  # C MuJoCo + CNN: 32 trials on 16 workers (~100 ms a frame on one core: ~15-40 s a trial), then the same 32 trials
  # in MJX with the CNN (accuracy side by side); then MJX's CNN throughput at its largest batch; the oracle baseline last.
  run c_mujoco_baseline_cnn 200 python benchmarks/c_mujoco_baseline.py --perception cnn --n "${CNN_C_N:-32}" \
      --max-moves 300 --out "$W/cbase_cnn.json"
  run closed_loop 200 python benchmarks/closed_loop.py --sizes 16384 --cnn-sizes 16384 \
      --perception cnn --max-moves 3 --ref-moves 300 --reps 1 --out "$W/closed.json"
  run c_mujoco_baseline 90 python benchmarks/c_mujoco_baseline.py --n 64 --max-moves 300 --no-mjx --out "$W/cbase.json"
fi
if [ "$PART" = main ] || [ "$PART" = all ]; then
  # CNN batches run in chunks within the engine's memory cap for the card (each row names its chunk);
  # oracle and CNN at the same sizes, so the CNN's own cost is the difference.
  run closed_loop 220 python benchmarks/closed_loop.py --sizes 16384 4096 1024 65536 --cnn-sizes 16384 1024 4096 \
      --perception oracle cnn --max-moves 3 --ref-moves 300 --reps 1 --step-json "$W/step.json" \
      --out "$W/closed.json"
  # the closed loop's first two oracle programs again: loaded from the compilation cache, not compiled
  run memory 60 python benchmarks/memory.py --sizes 16384 65536 --analysis-moves 3 --max-moves 300 --out "$W/memory.json"
fi
if [ "$PART" = tuning ] || [ "$PART" = all ]; then
  # Timed at a large batch (SPEED_N trials, SPEED_DISTINCT of them drawn and tiled): up to ~4096 trials a GPU move is
  # latency-bound (benchmarks/RESULTS.md), so a small batch ranks settings by their number of steps, not their
  # work. At 8192, ~46 s a setting's run on an H100 (from the fixed batch's 88 trials/s of 300 moves, 2026-12-15), the
  # budget holds about the first four settings; the rest are skipped and logged.
  run speed_tuning "${SPEED_BUDGET:-420}" python benchmarks/speed_tuning.py --n "${SPEED_N:-8192}" --distinct "${SPEED_DISTINCT:-64}" \
      --max-moves 150 --settings ${SPEED_SETTINGS:-reference default dt_10ms support_points_5 newton_4_6 cg_10_10 \
      sparse_jacobian newton_6_6} --out "$W/tuning.json"
fi
if [ "$PART" = extra ] || [ "$PART" = all ]; then
  # Cold and warm `mjx-push run` (fresh cache folder, then the same command again). PYTHONSAFEPATH: the checkout's
  # mjx_push/ (without scenes/, tuning/, hardware/) must not shadow the laid-out package that device_env.sh builds.
  if [ -z "${SKIP_CLI:-}" ] && [ "$(left)" -gt 150 ]; then
    for k in cold warm; do
      [ $k = cold ] && rm -rf /tmp/mjx_push_cache_cli
      s=$(date +%s.%N)
      MJX_PUSH_CACHE_DIR=/tmp/mjx_push_cache_cli PYTHONSAFEPATH=1 timeout 200 python -m mjx_push.cli run scenes/examples/quick_push.yaml \
        --out "$W/cli_$k" --no-progress 2>&1 | grep -v -E "Failed to import" | tail -2 | tee -a "$LOG"
      e=$(date +%s.%N)
      echo "== mjx-push run scenes/examples/quick_push.yaml: $k cache, wall $(python -c "print(round($e-$s,1))") s" | tee -a "$LOG"
      python -c "import json; d=json.load(open('$W/cli_$k/results.json'))['summary']; json.dump({'benchmark':'cli_run_$k','cache':'$k','wall_s':round($e-$s,1),'summary_wall':d.get('wall_time_s')}, open('$W/cli_$k.json','w'))" 2>/dev/null
    done
  else
    echo "== mjx-push cold/warm: skipped, $(left) s left" | tee -a "$LOG"
  fi
  # MEM_PROBES: batches to probe first, smallest first (a failed allocation can leave the allocator fragmented for
  # the probes after it in the same process).
  run memory_bisect "${MEM_BUDGET:-300}" python benchmarks/memory.py --sizes 16384 --analysis-moves 3 --max-moves 300 --bisect \
      --max-probes 6 ${MEM_PROBES:+--probe-sizes $MEM_PROBES} --out "$W/memory.json"
  # Run-to-run determinism: the same compiled batch twice, default and with XLA's deterministic GPU ops (speed and
  # accuracy of the flag against the default as well); DET=0 skips it.
  if [ "${DET:-1}" = 1 ]; then
    run determinism 300 python benchmarks/speed_tuning.py --n "${DET_N:-256}" --max-moves 150 --settings default \
        --repeat-check --xla-flags=--xla_gpu_deterministic_ops=true --out "$W/determinism.json"
  fi
  # One XLA-flags variant of the default setting (accuracy and speed against the default itself); XLA_VARIANT=0 skips it.
  if [ "${XLA_VARIANT:-1}" = 1 ]; then
    run xla_flags 400 python benchmarks/speed_tuning.py --n 64 --max-moves 150 --settings default \
        --xla-flags=--xla_gpu_triton_gemm_any=True --out "$W/tuning_xla.json"
  fi
fi

python benchmarks/plot_results.py "$W"/step.json "$W"/closed.json "$W"/cbase.json "$W"/cbase_cnn.json "$W"/memory.json "$W"/tuning.json \
  "$W"/tuning_xla.json "$W"/pool.json "$W"/cli_cold.json "$W"/cli_warm.json \
  --combined "$OUT/bench_results.json" --png-dir "$OUT" 2>&1 | tee -a "$LOG"
echo "== done in $(( $(date +%s) - T0 )) s; files in $OUT:" | tee -a "$LOG"; ls -la "$OUT" | tee -a "$LOG"
