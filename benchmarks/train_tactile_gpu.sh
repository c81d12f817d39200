#!/usr/bin/env bash
# Train the Table 2 pose CNN on the GPU in a few variants and bring back the one with the lowest
# validation MSE (standardised outputs; the held-back test split plays no part in the choice).
#
#   . benchmarks/device_env.sh || exit 1; bash benchmarks/train_tactile_gpu.sh
#
# Needs .tactile_run/samples8k.npz (carry it): Sobol labels and slide/roll shears for 8000 train,
# 2000 val, 2000 test poses, written on a machine with SciPy by
#   python -c "from mjx_push.tactile import dataset as ds; ds.save_samples('.tactile_run/samples8k.npz', {'train': 8000, 'val': 2000, 'test': 2000}, 0)"
# (the val and test splits are the ones the shipped checkpoint was scored on).
# DRY=1 CONFIG=small runs the plumbing on a CPU in a minute.
# Writes to $OUT: log.txt, summary.json (every variant's validation and test figures) and best.tgz
# (the chosen run: weights.npz, config.json). Finish it here with
#   python -c "from mjx_push.tactile import train; train.finalize('DIR')"
set -u
OUT=${OUT:-/tmp/cnn_out}
W=/tmp/cnn_work
mkdir -p "$OUT" "$W"
LOG="$OUT/log.txt"
S=.tactile_run/samples8k.npz
run() {  # run NAME N_TRAIN TIME_LIMIT_S EXTRA...
  local name=$1 n=$2 tl=$3; shift 3
  echo "== $name: n_train $n, time limit $tl s, $*" | tee -a "$LOG"
  python -m mjx_push.tactile.train --out "$W/$name" --config "${CONFIG:-default}" --n-train "$n" --n-val ${N_EVAL:-2000} --n-test ${N_EVAL:-2000} \
    --epochs 100 --seed 0 --samples "$S" --time-limit-s "$tl" --no-orbax --no-save-data --no-progress "$@" 2>&1 \
    | grep -v -E "Failed to import (warp|mujoco_warp)" | tail -n 8 | tee -a "$LOG"
}
{ date -Is; nvidia-smi --query-gpu=name --format=csv,noheader; } 2>&1 | tee -a "$LOG"
# VARIANTS: NAME:N_TRAIN:TIME_LIMIT_S:PATIENCE ... (DRY=1: a plumbing check on a CPU, seconds of training)
if [ -n "${DRY:-}" ]; then VARIANTS=${VARIANTS:-"dry_a:64:5:3 dry_b:128:5:3"}; fi
for v in ${VARIANTS:-n2000_p30:2000:90:30 n8000_p20:8000:170:20}; do
  IFS=: read -r name n tl pat <<< "$v"
  run "$name" "$n" "$tl" --patience "$pat"
done
python - "$W" "$OUT" <<'PY' 2>&1 | tee -a "$LOG"
import json, os, sys, tarfile
from mjx_push.tactile.train import best_val_mse
w, out = sys.argv[1:]
rows = {}
for name in sorted(os.listdir(w)):
    p = os.path.join(w, name, "config.json")
    if not os.path.exists(p):
        continue
    m = json.load(open(p))
    t = m["training"]
    rows[name] = {"best_epoch": t["best_epoch"], "epochs_run": t["epochs_run"], "stopped": t["stopped"],
                  "val_mse_at_best": best_val_mse(m),
                  "train_s": t["train_s"], "test_mae": m["test"]["mae"], "n_train": t["n_train"]}
    print(name, rows[name])
best = min((r["val_mse_at_best"], n) for n, r in rows.items() if r["val_mse_at_best"] is not None)[1]
print("chosen by validation MSE:", best)
json.dump({"variants": rows, "chosen": best}, open(os.path.join(out, "summary.json"), "w"), indent=2)
with tarfile.open(os.path.join(out, "best.tgz"), "w:gz") as tf:
    for f in ("weights.npz", "config.json"):
        tf.add(os.path.join(w, best, f), arcname=f"{best}/{f}")
PY
ls -la "$OUT" | tee -a "$LOG"
