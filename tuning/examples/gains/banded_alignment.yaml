# Table 1's gains with a banded alignment integral (control.Gains.align_int_band): align_ki 0.02, summed only
# while the target bearing is within 15 deg. On the paper's convex cells it took the mean y_targ from 8.61 to
# 6.23 mm and from 9.09 to 6.76 mm in two runs (benchmarks/RESULTS.md, *An alignment integral that starts once
# the bearing is small*). The start of tuning/examples/cpu_convex_int_band.yaml.
gains:
  kp: [0, 0, 0.9, 0.9, 0.9, 0]
  ki: [0, 0, 0.1, 0.1, 0.1, 0]
  kd: [0, 0, 0, 0, 0, 0]
  int_clip: [5, 5, 5, 25, 25, 25]
  align_kp: 0.2
  align_ki: 0.02
  align_kd: 0.5
  align_clip: 5.0
  approach_radius: 60.0
  stop_radius: 20.0
  reference_contact: [0, 0, 2, 0, 0, 0]
  align_int_band: 15.0
