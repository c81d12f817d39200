# Convex-surface gains for the calibrated 700 mm sheet: gains/banded_convex.yaml (Table 1's with align_ki 0.03
# summed within 15 deg of the target bearing, align_kd 1.2) with align_kp 0.25 instead of 0.2. Chosen on the
# paper's Experiment 2 convex cells (corner placements, 30 trials, 2-core CPU, 2026-12-22) from six variants of
# banded_convex.yaml: 2.76 mm against its 3.00 (benchmarks/RESULTS.md, *Held out on the calibrated sheet*). Held out
# (tuning/examples/cpu_convex_banded_700_heldout.yaml) it lost: 3.47 mm against banded_convex.yaml's 3.09, so
# banded_convex.yaml stays the convex set; this file is the record of that selection.
gains:
  kp: [0, 0, 0.9, 0.9, 0.9, 0]
  ki: [0, 0, 0.1, 0.1, 0.1, 0]
  kd: [0, 0, 0, 0, 0, 0]
  int_clip: [5, 5, 5, 25, 25, 25]
  align_kp: 0.25
  align_ki: 0.03
  align_kd: 1.2
  align_clip: 5.0
  approach_radius: 60.0
  stop_radius: 20.0
  reference_contact: [0, 0, 2, 0, 0, 0]
  align_int_band: 15.0
