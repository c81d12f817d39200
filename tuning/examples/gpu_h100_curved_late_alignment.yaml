# The curved surfaces' late-alignment schedule, tuned per surface on all five prisms, for a GPU lease's `tune` lane:
#   TUNE_SPEC=tuning/examples/gpu_h100_curved_late_alignment.yaml TUNE_S=1400 bash benchmarks/device_pipeline.sh start tune
# Why this shape: the curved error is made before the 60 mm approach zone, on the diagonal approaches of starts 1
# and 3 (docs/reproduce.md, *The curved surfaces*). A hand sweep that raised align_kp to 0.6 below ~130 mm and kept
# the zone halved the concave mean (6.90 -> 3.53 mm, 30 trials) and left the convex one at 8.4 mm; an integral
# in the alignment did not help either (benchmarks/RESULTS.md). This job starts from that schedule (far = the
# paper's gains, near = align_kp 0.6 below the blend radius, the zone kept) and tunes, per surface, the near
# alignment gains, the far alignment gains and the blend. Held-out: start 2 (never trained on) and an untrained
# face angle. Not run yet.
name: gpu_h100_curved_late_alignment
seed: 0
precision: float32
max_moves: 250
train:
  - objects: [blue_square, red_square, yellow_triangle, circle, hexagon]
    surfaces: [convex, concave]
    starts: [start1, start3]
    placement: corner
    trials: 1
  - objects: [blue_square, red_square, yellow_triangle, circle, hexagon]
    surfaces: [convex, concave]
    starts: [start1]
    placement: face
    contact_offset_mm: [-10, 10]
    contact_angle_deg: [-10]
    trials: 1
heldout:
  - objects: [blue_square, red_square, yellow_triangle, circle, hexagon]
    surfaces: [convex, concave]
    starts: [start2]
    placement: corner
    trials: 4
  - objects: [blue_square, red_square, yellow_triangle, circle, hexagon]
    surfaces: [convex, concave]
    starts: [start1]
    placement: face
    contact_offset_mm: [0]
    contact_angle_deg: [10]
    trials: 2
free:
  align_kp: true
  align_kd: true
per_surface: true
schedule:
  blend_radius_mm: 130
  blend_width_mm: 15
  near_alignment_scale: 1.0   # the near set starts as the paper's gains ...
  near: {align_kp: 0.6}       # ... with the sweep's stronger alignment
  keep_approach_zone: true
  free_sets: [near, far]
  free_blend: true
estimator: {name: smoothed, sigma: 0.1, pairs: 8}
check: {settings: 2, radius: 0.2, trials: 60, pairs: 8}
optimizer: {name: adam, learning_rate: 0.1, clip_norm: 1.0, schedule: cosine, final_fraction: 0.3}
batch_size: 40          # the whole training pool (40 trials: 8 an object), fresh perception noise each step
steps: 10
eval_every: 2
chunk: 256              # rows per primal call of one object: a step's 8 x 8 pairs x 2 = 128 (+ held-out 12)
time_budget_s: 1400
