# The banded alignment integral on the convex surface, tuned (2-core CPU, ~30 min):
#   mjx-push tune tuning/examples/cpu_convex_int_band.yaml --out out/tune_convex_int_band
# gains/banded_alignment.yaml (align_ki 0.02 inside a 15 deg band) was the largest single change measured on the
# convex surface (8.61 -> 6.23 and 9.09 -> 6.76 mm against Gains.paper(), benchmarks/RESULTS.md). This job starts
# there with no schedule and tunes the alignment PID (kp, ki, kd: 3 coordinates) on cpu_convex_all_starts.yaml's
# trials: all three starts in training, face placements at an untrained offset and angle held out.
extends: cpu_convex_all_starts.yaml
name: cpu_convex_int_band
base_gains: gains/banded_alignment.yaml
schedule: false
free:
  align_ki: {transform: log, bounds: [0.001, 0.2]}
