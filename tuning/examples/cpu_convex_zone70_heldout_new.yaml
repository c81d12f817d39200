# gains/banded_convex_zone70.yaml on 270 face-placed convex trials that no selection or earlier held-out job has
# seen (seed 13's draws of cpu_convex_banded_heldout_fresh.yaml's family: the five prisms, all three starts,
# contact offsets -8 / 0 / +8 mm, angles -5 / +5 deg, three randomised trials a cell), paired with Gains.paper()
# (2-core CPU, ~15 min):
#   mjx-push tune tuning/examples/cpu_convex_zone70_heldout_new.yaml --out out/heldout_convex_zone70_new
extends: cpu_convex_zone70_heldout_fresh.yaml
name: cpu_convex_zone70_heldout_new
seed: 13
