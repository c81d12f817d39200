# All five prisms of Experiment 2, one gain set per surface, for a GPU lease's `tune` lane:
#   TUNE_SPEC=tuning/examples/gpu_h100_prisms.yaml TUNE_S=1400 bash benchmarks/device_pipeline.sh start tune
# Why all five: on the plane the blue square wants a weak target alignment (align_kp 0.1) and the circle
# a strong one (0.3), and a distance schedule serves neither (benchmarks/RESULTS.md, "The alignment gain on
# the plane, a fresh seed"), so a gain set tuned on one prism does not carry to the others. Training:
# starts 1 and 3, corner and face placements; held-out: start 2 (never trained on) and an untrained angle.
# Five objects compile five programs (reproduce's took 74-106 s each on an H100, benchmarks/RESULTS.md), so
# set-up and the estimator check take a good part of TUNE_S; `--resume` continues the job on the next lease.
# Not run yet.
name: gpu_h100_prisms_per_surface
seed: 0
precision: float32
max_moves: 250
train:
  - objects: [blue_square, red_square, yellow_triangle, circle, hexagon]
    surfaces: [planar, convex, concave]
    starts: [start1, start3]
    placement: corner
    trials: 1
  - objects: [blue_square, red_square, yellow_triangle, circle, hexagon]
    surfaces: [planar, convex, concave]
    starts: [start1]
    placement: face
    contact_offset_mm: [-10, 10]
    contact_angle_deg: [-10]
    trials: 1
heldout:
  - objects: [blue_square, red_square, yellow_triangle, circle, hexagon]
    surfaces: [planar, convex, concave]
    starts: [start2]
    placement: corner
    trials: 4
  - objects: [blue_square, red_square, yellow_triangle, circle, hexagon]
    surfaces: [planar, convex, concave]
    starts: [start1]
    placement: face
    contact_offset_mm: [0]
    contact_angle_deg: [10]
    trials: 2
free:
  kp: [alpha, beta]
  ki: [alpha]
  align_kp: true
  align_kd: true
per_surface: true
estimator: {name: smoothed, sigma: 0.1, pairs: 8}
check: {settings: 2, radius: 0.2, trials: 60, pairs: 8}   # 60: the first GPU check's 16 gave its FD reference SNR < 1 (docs/tuning.md)
optimizer: {name: adam, learning_rate: 0.1, clip_norm: 1.0, schedule: cosine, final_fraction: 0.3}
batch_size: 60          # the whole training pool (60 trials: 12 an object), fresh perception noise each step
steps: 10
eval_every: 2
chunk: 256              # rows per primal call of one object: a step's 12 x 8 pairs x 2 = 192 (+ held-out 18)
time_budget_s: 1400
