# Gradient refinement of gains/banded_convex.yaml on the convex training cells (2-core CPU, ~65 min):
#   mjx-push tune tuning/examples/cpu_convex_banded_refine.yaml --out out/convex_banded_refine
# The smoothed estimator (antithetic Gaussian perturbations of the three alignment gains, 4 pairs a trial) on
# batches of 20 of cpu_convex_all_starts.yaml's 25 training cells (corner placements, and face placements at
# offset -10 mm, angle -10 deg); the held-out table pairs the result with Gains.paper() on
# cpu_convex_banded_heldout.yaml's 90 face-placed trials, which no selection of the banded gains used.
extends: cpu_convex_banded_heldout.yaml
name: cpu_convex_banded_refine
free:
  align_kp: true
  align_ki: true
  align_kd: true
estimator: {name: smoothed, sigma: 0.1, pairs: 4}
optimizer: {name: adam, learning_rate: 0.05, clip_norm: 1.0, schedule: cosine, final_fraction: 0.3}
batch_size: 20
steps: 6
eval_every: 6
time_budget_s: 3900
