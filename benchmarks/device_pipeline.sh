#!/usr/bin/env bash
# One GPU lease for the long jobs, run as detached lanes that outlive a single 10-minute device call:
#
#   . benchmarks/device_env.sh || exit 1; bash benchmarks/device_pipeline.sh start; bash benchmarks/device_pipeline.sh collect 560
#   . benchmarks/device_env.sh || exit 1; bash benchmarks/device_pipeline.sh collect 560     # the next call(s)
#
# Lanes (each a `setsid` process, so it survives the call that started it while the machine stays held):
#   cnn    train the pose CNN variants (train_tactile_gpu.sh), install the better of the new best and the
#          shipped checkpoint (lower validation MSE) into the copied package (SKIP_TRAIN=1: keep the shipped), then
#          `mjx-push reproduce --experiment 1 2 3 --perception cnn` (all 710 trials; a few processes, SPLIT,
#          merged into one report; REPRO_ARGS set: one process with those arguments)
#   tune   `mjx-push tune tuning/examples/gpu_h100.yaml` with --time-budget $TUNE_S (default 700)
#   oracle `mjx-push reproduce --experiment 1 2 3 --perception oracle` (all 710 trials, split as for cnn)
#   sweep  `benchmarks/gain_sweep.py --together` one process an object of $SWEEP_OBJECTS (default the five prisms),
#          with $SWEEP_ARGS (default: the planar align_kp x align_kd grid, 10 trials a cell), merged into sweep/all
#   bench  waits until the other lanes of the same `start` have ended (the GPU and CPUs are then quiet), then
#          `run_all_gpu.sh $BENCH_PART` (default all) with TOTAL_S=$BENCH_S (default 900) into $COL/bench;
#          BENCH_UNTIL=S instead ends it S seconds after `start` (what is left of a lease's device time)
# A dry run of the plumbing on a CPU (a few minutes; what each lane runs shrinks to a few trials):
#   DRY=1 CONFIG=small N_EVAL=64 TUNE_SPEC=tuning/examples/quick_cpu.yaml TUNE_S=60 \
#   REPRO_ARGS="--quick --experiment 1 --offsets 0 --angles 0 --max-moves 3" bash benchmarks/device_pipeline.sh start
# The lanes share the GPU and the CPUs, so their wall times are those of concurrent jobs (logged per step).
# `collect S` waits until every lane has ended or S seconds have passed, then packs each lane's folder into
# $OUT/<lane>.tgz (logs, reports, checkpoints; the CNN weights as $OUT/cnn_best.tgz) and prints the lanes' states;
# it packs them every 60 s while it waits too, so a call cut short by the device's limit still returns them.
set -u
ROOT=/tmp/pipe
COL=$ROOT/col
LANES="cnn tune oracle"
mode=${1:?usage: device_pipeline.sh start [LANES...] | collect WAIT_S}
shift

stamp() { echo "== $(date -Is) $*"; }

train_and_install() {
  cd "$ROOT/src" || return 1
  OUT=$COL/cnn/train bash "$ROOT/src/benchmarks/train_tactile_gpu.sh" || return 1
  stamp "install checkpoint"
  python - "$COL/cnn/train" /tmp/pkg/mjx_push/tactile/checkpoints/default <<'PY'
import json, os, shutil, sys, tarfile
from mjx_push.tactile.train import best_val_mse
train, dest = sys.argv[1:]
summary = json.load(open(os.path.join(train, "summary.json")))
new = summary["variants"][summary["chosen"]]["val_mse_at_best"]
old = best_val_mse(json.load(open(os.path.join(dest, "config.json"))))
print(f"validation MSE: new {summary['chosen']} {new:.5f}, shipped {old:.5f}")
if new < old:
    with tarfile.open(os.path.join(train, "best.tgz")) as tf:
        tf.extractall(os.path.join(train, "best"))
    src = os.path.join(train, "best", summary["chosen"])
    shutil.rmtree(dest)
    shutil.copytree(src, dest)
    print("installed the new checkpoint for the CNN runs")
else:
    print("kept the shipped checkpoint for the CNN runs")
PY
}

# The paper's 710 trials as a few processes side by side (SPLIT: '|' between processes, 'EXPERIMENTS:OBJECTS' each;
# Exp. 1 with Exp. 2's blue square): at these batch sizes a GPU run is latency-bound, so one process leaves the card
# idle between its small kernels, and too many time-share it (measured below). Trial seeds depend
# only on (seed, experiment, object), Exp. 3's orientations do not depend on which objects run with it, and each
# object's trials form the same batch, so the report has the same trials.
# SPLIT_ARGS: extra arguments for every part (a dry run: "--quick --max-moves 3").
# Measured on an H100 (benchmarks/RESULTS.md, 2026-12-14 18:06): 10 processes a lane, 20 on the card, time-share it
# (each ran 650-800 s, even 10 trials) and the CNN's 300-trial blue-square batch ran out of memory compiling beside
# the others; hence 4 processes a lane, each running its objects one after the other.
SPLIT=${SPLIT:-"1 2:blue_square|2:red_square yellow_triangle|2:circle hexagon|3:mustard_bottle spray_bottle mug soft_toy rubiks_cube"}
# Each part's share of the card (XLA_PYTHON_CLIENT_MEM_FRACTION): on 2026-12-15 (H100) the 8 parts of the cnn and
# oracle lanes, each growing its own allocator, took the card's memory within a minute of starting and 6 of them
# died (CUDA out of memory, cuSolver handles, CUDA graphs). A CNN part needs < 8.4 GB (reproduce's 512-trial CNN
# chunks), an oracle part far less; 4 x 0.15 + 4 x 0.07 = 0.88 of the card leaves the rest to the CUDA libraries.
MEM_FRACTION_CNN=${MEM_FRACTION_CNN:-0.15}
MEM_FRACTION_ORACLE=${MEM_FRACTION_ORACLE:-0.07}

reproduce_all() {  # reproduce_all PERCEPTION COMPILE_WORKERS: Experiments 1-3 into $COL/PERCEPTION/repro
  cd /tmp || return 1
  local out=$COL/$1/repro
  stamp "reproduce $1 start"
  if [ -n "${REPRO_ARGS:-}" ]; then  # a custom (e.g. dry) run: one process
    python -m mjx_push.cli reproduce --experiment 1 2 3 --perception "$1" --out "$out" --no-progress \
      --compile-workers "$2" ${REPRO_ARGS} 2>&1 | grep --line-buffered -v -E "Failed to import (warp|mujoco_warp)"
  else
    local k=0 part frac
    [ "$1" = cnn ] && frac=$MEM_FRACTION_CNN || frac=$MEM_FRACTION_ORACLE
    IFS='|' read -ra parts <<< "$SPLIT"
    for part in "${parts[@]}"; do
      k=$((k + 1))
      XLA_PYTHON_CLIENT_MEM_FRACTION=$frac python -m mjx_push.cli reproduce --experiment ${part%%:*} --objects ${part#*:} --perception "$1" \
        --out "$COL/$1/part$k" --no-progress --compile-workers 1 ${SPLIT_ARGS:-} > "$COL/$1/part$k.log" 2>&1 &
    done
    wait
    grep -h -v -E "Failed to import (warp|mujoco_warp)" "$COL/$1"/part*.log
    mkdir -p "$out/raw" && cp "$COL/$1"/part*/raw/*.npz "$out/raw/" && rm -rf "$COL/$1"/part*/  # logs stay
    python -m mjx_push.cli reproduce --experiment 1 2 3 --perception "$1" --out "$out" --report-only --no-progress \
      2>&1 | grep --line-buffered -v -E "Failed to import (warp|mujoco_warp)"
  fi
  stamp "reproduce $1 end"
}

lane_cnn() {
  [ -n "${SKIP_TRAIN:-}" ] || train_and_install || return 1
  reproduce_all cnn 3
}

lane_tune() {
  cd /tmp || return 1
  stamp "tune start"
  python -m mjx_push.cli tune "$ROOT/src/${TUNE_SPEC:-tuning/examples/gpu_h100.yaml}" --out "$COL/tune/job" --no-progress \
    --time-budget "${TUNE_S:-700}" 2>&1 | grep --line-buffered -v -E "Failed to import (warp|mujoco_warp)"
  stamp "tune end"
}

lane_oracle() { reproduce_all oracle 2; }

lane_sweep() {  # one gain_sweep.py process an object (a batch of every variant each), then one merged report
  cd "$ROOT/src" || return 1
  local o out=$COL/sweep
  stamp "sweep start"
  for o in ${SWEEP_OBJECTS:-blue_square red_square yellow_triangle circle hexagon}; do
    python benchmarks/gain_sweep.py --out "$out/$o" --objects "$o" --together ${SWEEP_ARGS:---surfaces planar \
      --trials 10 --grid align_kp=0.1,0.15,0.2,0.25,0.3 --grid align_kd=0.25,0.5,1.0,1.5} > "$out/$o.log" 2>&1 &
  done
  wait
  grep -h -v -E "Failed to import (warp|mujoco_warp)" "$out"/*.log
  python benchmarks/gain_sweep.py --out "$out/all" --merge "$out"/*/gain_sweep.json
  stamp "sweep end"
}

lane_bench() {  # after the other lanes: timings of a quiet machine, not of concurrent jobs
  local l
  for l in $BENCH_AFTER; do
    while [ ! -f "$COL/$l/rc" ]; do sleep 5; done
  done
  local total=${BENCH_S:-900}
  [ -n "${BENCH_UNTIL:-}" ] && total=$(( T_START + BENCH_UNTIL - $(date +%s) ))
  stamp "bench start (after: ${BENCH_AFTER:-none}; ${total} s)"
  cd "$ROOT/src" || return 1
  OUT=$COL/bench TOTAL_S=$total bash benchmarks/run_all_gpu.sh "${BENCH_PART:-all}"
  stamp "bench end"
}

case "$mode" in
  start)
    rm -rf "$ROOT" && mkdir -p "$ROOT/src" "$COL" || exit 1
    cp -r benchmarks tuning scenes "$ROOT/src/" || exit 1
    [ -d .tactile_run ] && cp -r .tactile_run "$ROOT/src/"  # the cnn lane's training samples, where carried
    BENCH_AFTER=$(for l in ${*:-$LANES}; do [ "$l" = bench ] || printf '%s ' "$l"; done)
    T_START=$(date +%s)
    export DRY CONFIG N_EVAL VARIANTS SKIP_TRAIN REPRO_ARGS SPLIT SPLIT_ARGS MEM_FRACTION_CNN MEM_FRACTION_ORACLE SWEEP_OBJECTS SWEEP_ARGS TUNE_SPEC TUNE_S BENCH_PART BENCH_S BENCH_UNTIL QUICK BENCH_AFTER T_START
    { nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader; nproc; } > "$COL/device.txt" 2>&1
    for lane in ${*:-$LANES}; do
      mkdir -p "$COL/$lane"
      (export -f stamp train_and_install reproduce_all "lane_$lane"; export ROOT COL;
       setsid bash -c "{ stamp 'lane $lane start'; lane_$lane; echo \$? > '$COL/$lane/rc'; stamp 'lane $lane end'; } \
         > '$COL/$lane/lane.log' 2>&1" < /dev/null &)
    done
    sleep 2; echo "started: $(ls "$COL")";;
  collect)
    wait_s=${1:?collect WAIT_S}; t0=$(date +%s); last=$t0
    pack() {  # every lane's folder into $OUT (also every 60 s while waiting: a call cut short still returns them)
      local d lane
      for d in "$COL"/*/; do
        lane=$(basename "$d")
        # the device returns files of <= 16 MiB: the CNN weights (best.tgz, 13 MB) travel on their own
        tar czf "${OUT:-/tmp}/$lane.tgz.part" -C "$COL" --exclude "$lane/train/best" --exclude "*.tgz" "$lane" \
          2>/dev/null && mv "${OUT:-/tmp}/$lane.tgz.part" "${OUT:-/tmp}/$lane.tgz"
        [ -f "$d/train/best.tgz" ] && cp "$d/train/best.tgz" "${OUT:-/tmp}/${lane}_best.tgz"
      done
    }
    while [ $(( $(date +%s) - t0 )) -lt "$wait_s" ]; do
      open=0; for d in "$COL"/*/; do [ -f "$d/rc" ] || open=1; done
      [ $open = 0 ] && break
      [ $(( $(date +%s) - last )) -ge 60 ] && { pack; last=$(date +%s); }
      sleep 5
    done
    cat "$COL/device.txt"
    for d in "$COL"/*/; do
      echo "== lane $(basename "$d"): rc $(cat "$d/rc" 2>/dev/null || echo running)"; tail -n 4 "$d/lane.log"
    done
    pack
    ls -la "${OUT:-/tmp}";;
  *) echo "unknown mode $mode (start | collect)"; exit 2;;
esac
