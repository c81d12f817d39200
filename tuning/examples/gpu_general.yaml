# Tuning that generalises, for one H100 (time-budgeted to end within ~8 minutes; --resume continues it):
#   python -m mjx_push.cli tune tuning/examples/gpu_general.yaml --out /tmp/general --no-progress
# Trials drawn from distributions: starts and targets anywhere on the foam (150-450 mm apart, the target's
# bearing from the start within +-110 deg), contact offsets and angles in ranges, the five prisms plus 24
# generated convex prisms, every surface; one gain set per surface. The held-out trials (the gains of the
# best step are kept: select best_heldout) have other starts, targets and generated prisms; the report set
# has others again, five- to eight-sided, which no step or selection saw. Free: the alignment PID (the
# integral in a band, as the hand-tuned curved-surface gains), its approach zone and the alpha servo,
# starting from the banded alignment (tuning/examples/gains/banded_concave.yaml's).
name: gpu_general
seed: 0
max_moves: 250
train:
  sample: 768
  objects: [blue_square, red_square, yellow_triangle, circle, hexagon]
  generated: {count: 24}
  surfaces: [planar, convex, concave]
  start_region: {margin_mm: 100, bearing_deg: [-110, 110]}
  target_region: {margin_mm: 80, distance_mm: [150, 450]}
  placement: face
  contact_offset_range_mm: [-15, 15]
  contact_angle_range_deg: [-15, 15]
heldout:
  sample: 192
  generated: {count: 12}
  surfaces: [planar, convex, concave]
  start_region: {margin_mm: 100, bearing_deg: [-110, 110]}
  target_region: {margin_mm: 80, distance_mm: [150, 450]}
  placement: face
  contact_offset_range_mm: [-15, 15]
  contact_angle_range_deg: [-15, 15]
report_heldout:
  sample: 192
  generated: {count: 12, sides: [5, 8]}
  surfaces: [planar, convex, concave]
  start_region: {margin_mm: 100, bearing_deg: [-110, 110]}
  target_region: {margin_mm: 80, distance_mm: [150, 450]}
  placement: face
  contact_offset_range_mm: [-15, 15]
  contact_angle_range_deg: [-15, 15]
select: best_heldout
per_surface: true
free:
  align_kp: true
  align_kd: {init: 0.8}
  align_ki: {transform: softplus, init: 0.02, scale: 0.02}
  align_int_band: {transform: bounded, bounds: [1, 180], init: 15}
  approach_radius: {init: 60}
  kp: [alpha]
estimator: {name: auto, sigma: 0.1, pairs: 4, mode: forward}
check: {settings: 2, radius: 0.2, trials: 48, pairs: 4}
optimizer: {name: adam, learning_rate: 0.1, clip_norm: 1.0, schedule: cosine, final_fraction: 0.3}
batch_size: 256         # a fresh quarter of the training pool each step
steps: 30
eval_every: 2
chunk: 2048             # rows per plain call: a smoothed step (256 x 4 pairs x 2) with the held-out 192
jvp_chunk: 2048         # rows per forward-mode call: a pathwise step (256 x 6 coordinates = 1536)
time_budget_s: 450
