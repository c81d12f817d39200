#!/usr/bin/env bash
# All 710 trials of the paper's Experiments 1-3 in ONE compiled program (`mjx-push reproduce --one-program`, a
# union scene: mjx_push/scenes/union.py), run twice in a row: "cold" (an empty compile cache) and "warm" (the
# first run's cache). Records the wall time of each whole command (set-up, compile, run, report) for issue #6's
# 710-trials-in-60-s target, and the runs' logs and reports.
#
#   . benchmarks/device_env.sh || exit 1; OUT=$OUT bash benchmarks/one_program_710.sh
#
# PERCEPTION (cnn), REPRO_ARGS (--pool-slots 710: every trial side by side, the run ends with the slowest trial),
# RUNS ("cold warm"), MJX_PUSH_CACHE_DIR (a fresh folder under /tmp, emptied first), TAG (a prefix of the file
# names, for several calls into one $OUT), KEEP_CACHE (1: keep what the cache holds), REPORTS (all: copy each run's report.md and aggregates.csv too; aggregates: only
# aggregates.csv; none).
set -u
: "${OUT:?set OUT to the folder for the logs}"
PERCEPTION=${PERCEPTION:-cnn}
REPRO_ARGS=${REPRO_ARGS:---pool-slots 710}
RUNS=${RUNS:-cold warm}
TAG=${TAG:-}
REPORTS=${REPORTS:-all}
export MJX_PUSH_CACHE_DIR=${MJX_PUSH_CACHE_DIR:-/tmp/one_program_710_cache}
[ "${KEEP_CACHE:-0}" = 1 ] || rm -rf "$MJX_PUSH_CACHE_DIR"
cd /tmp || exit 1  # the laid-out package (device_env.sh), not the checkout's mjx_push/
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader 2>/dev/null | tee "$OUT/card.txt"
for r in $RUNS; do
  t0=$(date +%s.%N)
  python -m mjx_push.cli reproduce --experiment 1 2 3 --perception "$PERCEPTION" --one-program --fresh --no-progress \
    --out "/tmp/one_program_710_$r" ${REPRO_ARGS} 2>&1 | grep --line-buffered -v -E "Failed to import (warp|mujoco_warp)" \
    | tee "$OUT/${TAG}log_$r.txt"
  rc=${PIPESTATUS[0]}
  t1=$(date +%s.%N)
  echo "${TAG}$r: rc $rc, wall $(python3 -c "print(f'{$t1 - $t0:.1f}')") s ($(date -u +%FT%TZ))" | tee -a "$OUT/wall.txt"
  [ "$REPORTS" = all ] && cp "/tmp/one_program_710_$r/report.md" "$OUT/${TAG}report_$r.md"
  [ "$REPORTS" = all ] || [ "$REPORTS" = aggregates ] && cp "/tmp/one_program_710_$r/aggregates.csv" "$OUT/${TAG}aggregates_$r.csv"
done
