# gains/banded_convex_zone70.yaml (banded_concave.yaml with the approach zone at 70 mm) on the convex surface, held
# out on the 270 fresh face-placed trials of cpu_convex_banded_heldout_fresh.yaml (seed 7) against Gains.paper()
# (2-core CPU, ~11 min): the same trials as banded_concave.yaml's 3.19 mm there.
#   mjx-push tune tuning/examples/cpu_convex_zone70_heldout_fresh.yaml --out out/heldout_convex_zone70_fresh
extends: cpu_convex_banded_heldout_fresh.yaml
name: cpu_convex_zone70_heldout_fresh
base_gains: gains/banded_convex_zone70.yaml
