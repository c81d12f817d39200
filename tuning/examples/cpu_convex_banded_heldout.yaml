# Held-out check of gains/banded_convex.yaml against Gains.paper() on the convex surface (2-core CPU, ~20 min):
#   mjx-push tune tuning/examples/cpu_convex_banded_heldout.yaml --out out/heldout_convex_banded
# Those gains were chosen on the paper's Experiment 2 convex cells (corner placements, H200 sweeps, seeds 0-2).
# With steps: 0 the tuner only evaluates: the report's held-out table pairs them with the paper's gains on 90
# face-placed trials (the five prisms, all three starts, contact offsets -5 / +5 mm, angles -10 / 0 / +10 deg),
# a scenario family the selection never saw, with the 95 % interval of the loss difference. Raise steps to let
# the smoothed estimator refine them from there (train set: cpu_convex_all_starts.yaml's).
extends: cpu_convex_all_starts.yaml
name: cpu_convex_banded_heldout
base_gains: gains/banded_convex.yaml
schedule: false
heldout:
  - objects: [blue_square, red_square, yellow_triangle, circle, hexagon]
    starts: [start1, start2, start3]
    placement: face
    contact_offset_mm: [-5, 5]
    contact_angle_deg: [-10, 0, 10]
    trials: 1
steps: 0
check: {enabled: false}
