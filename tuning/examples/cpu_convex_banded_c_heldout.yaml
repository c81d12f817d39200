# Held-out check of gains/banded_concave.yaml (align_ki 0.02 in a 15 deg band, align_kd 0.8) on the convex
# surface, against Gains.paper() (2-core CPU, ~20 min):
#   mjx-push tune tuning/examples/cpu_convex_banded_c_heldout.yaml --out out/heldout_convex_banded_c
# On the calibrated 700 mm sheet the Experiment 2 corner cells put that set level with gains/banded_convex.yaml on
# the convex surface (benchmarks/RESULTS.md, *The bent sheet's length, calibrated*); this is the same 90
# face-placed trials as cpu_convex_banded_heldout.yaml.
extends: cpu_convex_banded_heldout.yaml
name: cpu_convex_banded_c_heldout
base_gains: gains/banded_concave.yaml
