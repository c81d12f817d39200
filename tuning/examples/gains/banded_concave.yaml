# Concave-surface gains from the H200 sweeps of the banded alignment integral (benchmarks/RESULTS.md, *The banded
# alignment integral with a stronger alignment Kd*): Table 1's gains with align_ki 0.02 summed within 15 deg of
# the target bearing, and align_kd 0.8 instead of 0.5. On the paper's Experiment 2 concave cells (150 trials, two
# seeds) 3.09 and 3.02 mm against Gains.paper()'s 6.11 and 6.03; on the plane 1.75-1.76 against 1.45-1.56 mm.
# Those figures are on the 600 mm sheet assumed until 2026-12-22; on the calibrated 700 mm sheet see
# benchmarks/RESULTS.md, *Held out on the calibrated sheet*. It is also the convex surface's best set held out: the
# winner of an H100 sweep of eleven banded variants (150 convex corner trials each, 2.88 mm), 5.12 -> 3.17 mm against
# Gains.paper() on 270 fresh face-placed convex trials (*A GPU sweep of the banded convex gains*, 2026-12-22).
# With the approach zone at 70 mm it is banded_convex_zone70.yaml, the convex surface's set since (2.79-2.85 mm held out).
gains:
  kp: [0, 0, 0.9, 0.9, 0.9, 0]
  ki: [0, 0, 0.1, 0.1, 0.1, 0]
  kd: [0, 0, 0, 0, 0, 0]
  int_clip: [5, 5, 5, 25, 25, 25]
  align_kp: 0.2
  align_ki: 0.02
  align_kd: 0.8
  align_clip: 5.0
  approach_radius: 60.0
  stop_radius: 20.0
  reference_contact: [0, 0, 2, 0, 0, 0]
  align_int_band: 15.0
