# Held-out check of gains/banded_convex_700.yaml against Gains.paper() on the convex surface (2-core CPU, ~10 min):
#   mjx-push tune tuning/examples/cpu_convex_banded_700_heldout.yaml --out out/heldout_convex_banded_700
# The same 90 face-placed trials as cpu_convex_banded_heldout.yaml (a family the selection on corner placements
# never saw).
extends: cpu_convex_banded_heldout.yaml
name: cpu_convex_banded_700_heldout
base_gains: gains/banded_convex_700.yaml
