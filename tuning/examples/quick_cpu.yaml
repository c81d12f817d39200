# A tiny tuning job for a 2-core CPU (~3-4 minutes, a third of it compiling):
#   mjx-push tune tuning/examples/quick_cpu.yaml --out out/tune_quick
# Short pushes (the sensor starts 70 mm from the target), planar foam, three free gains, three
# steps. It exercises the whole job (estimator check, steps, checkpoints, held-out comparison,
# report); it is far too small to tune anything (see gpu_h100.yaml for a real job).
name: quick_cpu
seed: 0
max_moves: 30
train:
  objects: [blue_square]
  surfaces: [planar]
  starts: [[0, 200, 330, 0, 0, 0], [0, 185, 330, 10, 0, 0]]
  target: [0, 200, 400, 0, 0, 0]
  placement: face
  contact_offset_mm: [-10, 10]
  trials: 1
heldout:
  objects: [blue_square]
  surfaces: [planar]
  starts: [[0, 215, 330, -10, 0, 0]]
  target: [0, 200, 400, 0, 0, 0]
  placement: face
  contact_offset_mm: [-5, 5]
  trials: 1
free:
  align_kp: true
  align_kd: true
  kp: [alpha]
estimator: {name: auto, sigma: 0.1, pairs: 1}
check: {settings: 2, radius: 0.2, trials: 2, pairs: 2}
optimizer: {learning_rate: 0.1, schedule: constant}
batch_size: 4
steps: 3
chunk: 8
jvp_chunk: 8
fast_compile: true      # CPU: ~3x quicker XLA compiles, ~1.5x slower runs
