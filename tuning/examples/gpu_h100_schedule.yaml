# Gain scheduling on one H100 within ~8 minutes: per surface, two gain sets (near / far) blended
# by a sigmoid in the distance to the target, the hard 60 mm approach zone removed; otherwise
# as gpu_h100.yaml (read its comments). Needs the trial hook trial.run_trial(..., step_fn=...).
#   python -m mjx_push.cli tune tuning/examples/gpu_h100_schedule.yaml --out /tmp/tune_schedule
# 18 coordinates per surface (8 gains x near/far + blend radius and width).
name: gpu_h100_schedule
seed: 0
precision: float32
max_moves: 200
train:
  - objects: [blue_square]
    surfaces: [planar, convex, concave]
    starts: [start1, start3]
    placement: face
    contact_offset_mm: [-20, 0, 20]
    contact_angle_deg: [-10, 10]
    trials: 2
  - objects: [blue_square]
    surfaces: [planar, convex, concave]
    starts: [start1, start3]
    placement: corner
    contact_offset_mm: [-10, 10]
    trials: 2
heldout:
  - objects: [blue_square]
    surfaces: [planar, convex, concave]
    starts: [start2]
    placement: face
    contact_offset_mm: [-10, 10]
    trials: 8
  - objects: [blue_square]
    surfaces: [planar, convex, concave]
    starts: [start1]
    placement: corner
    contact_offset_mm: [0]
    trials: 8
  - objects: [blue_square]
    surfaces: [planar, convex, concave]
    starts: [start3]
    placement: face
    contact_offset_mm: [-10, 10]
    contact_angle_deg: [0]
    trials: 8
free:
  kp: [z, alpha, beta]
  ki: [z, alpha, beta]
  align_kp: true
  align_kd: true
per_surface: true
schedule:                # needs the trial hook trial.run_trial(..., step_fn=...)
  blend_radius_mm: 60
  blend_width_mm: 10
  near_alignment_scale: 0.1
  free_blend: true
estimator: {name: auto, sigma: 0.1, pairs: 8}
check: {settings: 2, radius: 0.2, trials: 8, pairs: 8}
optimizer: {name: adam, learning_rate: 0.15, clip_norm: 1.0, schedule: cosine, final_fraction: 0.3}
batch_size: 96          # the whole training pool (96 trials), fresh perception noise each step
steps: 12
eval_every: 1
chunk: 1664             # rows per primal call: a step (96 x 8 pairs x 2 + 120 held-out = 1656), the check's
                        # FD + smoothed rows (1424), the final comparison (240): one call each
jvp_chunk: 768          # rows per forward-mode call: the check's pathwise rows, (8 x 18 x 2 = 288)
time_budget_s: 440
