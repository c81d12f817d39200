# A real tuning job for one H100, time-budgeted to end within ~8 minutes:
#   python -m mjx_push.cli tune tuning/examples/gpu_h100.yaml --out /tmp/tune
# Blue square prism on all three surfaces, one gain set per surface (8 free gains each, 24
# coordinates); held-out: the paper's start 2 (never trained on) and untrained offsets, angles
# and placements (120 trials). The first run spends ~4 of its minutes on set-up, two compiles
# (primal and forward mode) and the estimator check, so it fits only a few steps before the
# budget stops it; `--resume` on the same --out continues from the checkpoint with the check's
# decision (no forward-mode compile when it chose the smoothed estimator). docs/tuning.md has
# the GPU commands.
name: gpu_h100_per_surface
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
estimator: {name: auto, sigma: 0.1, pairs: 8}
check: {settings: 2, radius: 0.2, trials: 16, pairs: 8}
optimizer: {name: adam, learning_rate: 0.15, clip_norm: 1.0, schedule: cosine, final_fraction: 0.3}
batch_size: 96          # the whole training pool (96 trials), fresh perception noise each step
steps: 12
eval_every: 1
chunk: 1664             # rows per primal call: a step (96 x 8 pairs x 2 + 120 held-out = 1656), the check's
                        # FD + smoothed rows (1568), the final comparison (240): one call each
jvp_chunk: 768          # rows per forward-mode call: the check's pathwise rows, a pathwise step (96 x 8)
time_budget_s: 440
