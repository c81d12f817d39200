# The tuned concave late-alignment schedule (cpu_concave_late_alignment.yaml's result: near align_kp 0.4698,
# align_kd 0.5939 below ~130 mm, the 60 mm zone kept) on cpu_convex_banded_heldout.yaml's 90 face-placed trials
# of the concave surface, paired with Gains.paper() (2-core CPU, ~9 min). That job held out 30 other trials.
#   mjx-push tune tuning/examples/cpu_concave_schedule_heldout.yaml --out out/heldout_concave_schedule
extends: cpu_convex_banded_heldout.yaml
name: cpu_concave_schedule_heldout
surfaces: [concave]
base_gains: paper
schedule:
  blend_radius_mm: 130
  blend_width_mm: 15
  near_alignment_scale: 1.0
  near: {align_kp: 0.4698, align_kd: 0.5939}
  keep_approach_zone: true
  free_sets: [near]
  free_blend: false
