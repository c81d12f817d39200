# gains/banded_concave.yaml (align_ki 0.02 in a 15 deg band, align_kd 0.8) on the convex surface, held out on the
# 270 fresh face-placed trials of cpu_convex_banded_heldout_fresh.yaml against Gains.paper() (2-core CPU, ~15 min):
#   mjx-push tune tuning/examples/cpu_convex_banded_c_heldout_fresh.yaml --out out/heldout_convex_banded_c_fresh
# This set won the H100 sweep of banded variants on Experiment 2's convex cells (benchmarks/RESULTS.md, *A GPU
# sweep of the banded convex gains*); this job repeats its GPU held-out check on the CPU, the device of the
# banded_convex.yaml figures it is compared with.
extends: cpu_convex_banded_heldout_fresh.yaml
name: cpu_convex_banded_c_heldout_fresh
base_gains: gains/banded_concave.yaml
