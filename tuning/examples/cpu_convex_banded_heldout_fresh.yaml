# A second, larger held-out check of gains/banded_convex.yaml on the convex surface (2-core CPU, ~20 min):
#   mjx-push tune tuning/examples/cpu_convex_banded_heldout_fresh.yaml --out out/heldout_convex_banded_fresh
# 270 face-placed trials (the five prisms, all three starts, contact offsets -8 / 0 / +8 mm, angles -5 / +5 deg,
# three randomised trials a cell, seed 7's draws): placements and draws that neither the selection of those gains
# nor cpu_convex_banded_heldout.yaml's 90 trials used, paired with Gains.paper() on the same trials.
extends: cpu_convex_banded_heldout.yaml
name: cpu_convex_banded_heldout_fresh
seed: 7
heldout:
  - objects: [blue_square, red_square, yellow_triangle, circle, hexagon]
    starts: [start1, start2, start3]
    placement: face
    contact_offset_mm: [-8, 0, 8]
    contact_angle_deg: [-5, 5]
    trials: 3
