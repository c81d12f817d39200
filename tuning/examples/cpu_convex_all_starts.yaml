# The convex surface with all three starts in training, near and far alignment PD free (2-core CPU, ~30 min):
#   mjx-push tune tuning/examples/cpu_convex_all_starts.yaml --out out/tune_convex_all
# cpu_convex_late_alignment.yaml trained on the diagonal starts only and lost on the held-out start 2 (its
# alignment got stronger; benchmarks/RESULTS.md, *Tuned late alignment on the curved surfaces*). Here every start
# trains (corner placements) and the far set's alignment is free too, for start 3's short approach; held out:
# face placements at an untrained offset and angle, all three starts. The rest is that job's (extends:).
extends: cpu_convex_late_alignment.yaml
name: cpu_convex_all_starts
train:
  - objects: [blue_square, red_square, yellow_triangle, circle, hexagon]
    starts: [start1, start2, start3]
    placement: corner
    trials: 1
  - objects: [blue_square, red_square, yellow_triangle, circle, hexagon]
    starts: [start1, start3]
    placement: face
    contact_offset_mm: [-10]
    contact_angle_deg: [-10]
    trials: 1
heldout:
  - objects: [blue_square, red_square, yellow_triangle, circle, hexagon]
    starts: [start1, start2, start3]
    placement: face
    contact_offset_mm: [0]
    contact_angle_deg: [10]
    trials: 2
schedule: {free_sets: [near, far]}
batch_size: 25
