# The convex surface with all three starts in training, near and far alignment PD free (2-core CPU, ~30 min):
#   mjx-push tune tuning/examples/cpu_convex_all_starts.yaml --out out/tune_convex_all
# cpu_convex_late_alignment.yaml trained on the diagonal starts only and lost on the held-out start 2 (its
# alignment got stronger; benchmarks/RESULTS.md, *Tuned late alignment on the curved surfaces*). Here every start
# trains (corner placements) and the far set's alignment is free too, for start 3's short approach; held out:
# face placements at an untrained offset and angle, all three starts.
name: cpu_convex_all_starts
seed: 0
precision: float32
max_moves: 250
train:
  - objects: [blue_square, red_square, yellow_triangle, circle, hexagon]
    surfaces: [convex]
    starts: [start1, start2, start3]
    placement: corner
    trials: 1
  - objects: [blue_square, red_square, yellow_triangle, circle, hexagon]
    surfaces: [convex]
    starts: [start1, start3]
    placement: face
    contact_offset_mm: [-10]
    contact_angle_deg: [-10]
    trials: 1
heldout:
  - objects: [blue_square, red_square, yellow_triangle, circle, hexagon]
    surfaces: [convex]
    starts: [start1, start2, start3]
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
  free_sets: [near, far]
  free_blend: false
estimator: {name: smoothed, sigma: 0.1, pairs: 4}
check: {settings: 1, radius: 0.2, trials: 10, pairs: 4}
optimizer: {name: adam, learning_rate: 0.1, clip_norm: 1.0, schedule: cosine, final_fraction: 0.3}
batch_size: 25
steps: 4
eval_every: 2
chunk: 64
pool_slots: 8
fast_compile: true
time_budget_s: 2700
