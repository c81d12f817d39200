# Convex-surface gains from the H200 sweeps of the banded alignment integral (benchmarks/RESULTS.md, *The banded
# alignment integral with a stronger alignment Kd*): Table 1's gains with align_ki 0.03 summed within 15 deg of
# the target bearing, and align_kd 1.2 instead of 0.5. On the paper's Experiment 2 convex cells (150 trials, two
# seeds) 4.86 and 4.76 mm against Gains.paper()'s 9.13 and 9.19. On the plane they are worse than Table 1's
# (2.07-2.45 against 1.45-1.82 mm): a per-surface set, e.g. `mjx-push reproduce --gains convex=THIS_FILE`.
# Those figures are on the 600 mm sheet assumed until 2026-12-22. On the calibrated 700 mm sheet: 3.21 mm on 30
# corner-placed convex trials, and 4.92 -> 3.09 mm against Gains.paper() on 90 held-out face-placed ones
# (benchmarks/RESULTS.md, *Held out on the calibrated sheet*), 5.01 -> 3.41 mm on 270 fresh ones
# (cpu_convex_banded_heldout_fresh.yaml; *A second, larger held-out check*).
gains:
  kp: [0, 0, 0.9, 0.9, 0.9, 0]
  ki: [0, 0, 0.1, 0.1, 0.1, 0]
  kd: [0, 0, 0, 0, 0, 0]
  int_clip: [5, 5, 5, 25, 25, 25]
  align_kp: 0.2
  align_ki: 0.03
  align_kd: 1.2
  align_clip: 5.0
  approach_radius: 60.0
  stop_radius: 20.0
  reference_contact: [0, 0, 2, 0, 0, 0]
  align_int_band: 15.0
