# gains/banded_convex_zone70.yaml on the convex surface, held out on cpu_convex_banded_heldout.yaml's 90 face-placed
# trials (offsets -5 / +5 mm, angles -10 / 0 / +10 deg) against Gains.paper() (2-core CPU, ~6 min): the trials of
# banded_concave.yaml's 3.16 mm and banded_convex.yaml's 3.09 mm on the calibrated sheet.
#   mjx-push tune tuning/examples/cpu_convex_zone70_heldout.yaml --out out/heldout_convex_zone70
extends: cpu_convex_banded_heldout.yaml
name: cpu_convex_zone70_heldout
base_gains: gains/banded_convex_zone70.yaml
