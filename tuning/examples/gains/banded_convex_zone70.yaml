# Convex-surface gains: gains/banded_concave.yaml (Table 1's gains with align_ki 0.02 summed within 15 deg of the
# target bearing, align_kd 0.8) with the target-alignment approach zone at 70 mm instead of the paper's 60.
# Chosen on 90 corner-placed convex trials of Experiment 2's cells (seed 11; benchmarks/RESULTS.md, *A larger
# approach zone on the convex surface*): zone 60 / 65 / 70 / 80 mm gave 2.60 / 2.32 / 2.25 / 2.45 mm on the same
# trials (2-core CPU, 2026-12-22). Held out against Gains.paper() (cpu_convex_zone70_heldout_new.yaml, _fresh.yaml and
# cpu_convex_zone70_heldout.yaml): 4.95 -> 2.79, 5.01 -> 2.85 and 4.92 -> 2.79 mm on 270, 270 and 90 face-placed trials.
gains:
  kp: [0, 0, 0.9, 0.9, 0.9, 0]
  ki: [0, 0, 0.1, 0.1, 0.1, 0]
  kd: [0, 0, 0, 0, 0, 0]
  int_clip: [5, 5, 5, 25, 25, 25]
  align_kp: 0.2
  align_ki: 0.02
  align_kd: 0.8
  align_clip: 5.0
  approach_radius: 70.0
  stop_radius: 20.0
  reference_contact: [0, 0, 2, 0, 0, 0]
  align_int_band: 15.0
