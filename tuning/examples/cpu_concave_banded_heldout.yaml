# cpu_convex_banded_heldout.yaml's held-out check on the concave surface, for gains/banded_concave.yaml
# (2-core CPU, ~9 min): 90 face-placed trials, paired with Gains.paper().
#   mjx-push tune tuning/examples/cpu_concave_banded_heldout.yaml --out out/heldout_concave_banded
extends: cpu_convex_banded_heldout.yaml
name: cpu_concave_banded_heldout
surfaces: [concave]
base_gains: gains/banded_concave.yaml
