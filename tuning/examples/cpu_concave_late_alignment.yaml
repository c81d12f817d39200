# The concave surface's late-alignment schedule on a 2-core CPU (~25 min), held-out against Gains.paper():
#   mjx-push tune tuning/examples/cpu_concave_late_alignment.yaml --out out/tune_concave
# A hand sweep that raised align_kp to 0.6 below ~130 mm and kept the 60 mm zone took the concave mean from
# 6.90 to 3.53 mm (30 trials, benchmarks/RESULTS.md, *A stronger alignment 60-130 mm from the target*). This job
# starts there and tunes the near set's alignment PD (2 coordinates) on the five prisms' diagonal starts, with
# start 2 and an untrained face angle held out. The GPU spec gpu_h100_curved_late_alignment.yaml does both
# curved surfaces with more trials and coordinates.
name: cpu_concave_late_alignment
seed: 0
precision: float32
max_moves: 250
train:
  - objects: [blue_square, red_square, yellow_triangle, circle, hexagon]
    surfaces: [concave]
    starts: [start1, start3]
    placement: corner
    trials: 1
  - objects: [blue_square, red_square, yellow_triangle, circle, hexagon]
    surfaces: [concave]
    starts: [start1]
    placement: face
    contact_offset_mm: [-10, 10]
    contact_angle_deg: [-10]
    trials: 1
heldout:
  - objects: [blue_square, red_square, yellow_triangle, circle, hexagon]
    surfaces: [concave]
    starts: [start2]
    placement: corner
    trials: 4
  - objects: [blue_square, red_square, yellow_triangle, circle, hexagon]
    surfaces: [concave]
    starts: [start1]
    placement: face
    contact_offset_mm: [0]
    contact_angle_deg: [10]
    trials: 2
free:
  align_kp: true
  align_kd: true
schedule:
  blend_radius_mm: 130
  blend_width_mm: 15
  near_alignment_scale: 1.0   # the near set starts as the paper's gains ...
  near: {align_kp: 0.6}       # ... with the sweep's stronger alignment
  keep_approach_zone: true
  free_sets: [near]
  free_blend: false
estimator: {name: smoothed, sigma: 0.1, pairs: 4}
check: {settings: 1, radius: 0.2, trials: 10, pairs: 4}
optimizer: {name: adam, learning_rate: 0.1, clip_norm: 1.0, schedule: cosine, final_fraction: 0.3}
batch_size: 20
steps: 4
eval_every: 2
chunk: 64
pool_slots: 8
fast_compile: true
time_budget_s: 2700
