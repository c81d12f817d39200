# The simulated UR5 of `mjx-push ur-sim --twin OBJECT` (loopback): the shipped UR5 + TacTip config
# with faster moves (the twin's physics is quasi-static at these speeds, like the MJX trial's taps)
# so a demo push takes minutes, not a quarter of an hour. `mjx-push deploy --robot IP` overrides ip.
ip: 127.0.0.1
work_frame_pose: [-85.0, -330.0, 70.0, 180.0, -90.0, 0.0]
# The twin's physical mount (ur-sim --twin-mount-pose, default this one).
tcp_offset_pose: [0.0, -80.0, 50.0, 90.0, 90.0, 0.0]
linear_speed_mm_s: 100.0
linear_accel_mm_s2: 500.0
stop_accel_mm_s2: 2000.0
safety:
  workspace_min_mm: [-10.0, -150.0, -100.0]
  workspace_max_mm: [60.0, 350.0, 500.0]
  max_translation_per_move_mm: 25.0
  max_rotation_per_move_deg: 20.0
  max_linear_speed_mm_s: 100.0
  max_linear_accel_mm_s2: 500.0
