"""The paper's numbers, in one place: Lloyd & Lepora, *Goal-Driven Robotic Pushing Using Tactile and
Proprioceptive Feedback* (``shared/paper/goal-driven-tactile-pushing.md``; ``shared/paper/NOTES.md`` works out
the frames). Everything that quotes the paper reads it from here.

Units as in the paper: mm and degrees (extrinsic xyz Euler angles).
"""

from __future__ import annotations

#: Table 1: the controller gains. Servo channels are (x, y, z [mm], alpha, beta, gamma [deg]).
TABLE1_GAINS = {
    "kp": (0.0, 0.0, 0.9, 0.9, 0.9, 0.0),
    "ki": (0.0, 0.0, 0.1, 0.1, 0.1, 0.0),
    "kd": (0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    "int_clip": (5.0, 5.0, 5.0, 25.0, 25.0, 25.0),
    "align_kp": 0.2,
    "align_ki": 0.0,
    "align_kd": 0.5,
    "align_clip": 5.0,
}
#: Section III.C: target alignment is off inside this distance of the target (mm) ...
APPROACH_RADIUS_MM = 60.0
#: ... and a push ends inside this one (mm).
STOP_RADIUS_MM = 20.0
#: The tactile servo's reference contact pose ^F p_S' (mm, deg): 2 mm deep, square to the surface.
REFERENCE_CONTACT = (0.0, 0.0, 2.0, 0.0, 0.0, 0.0)

#: Table 2: the pose CNN's held-back test MAE for z [mm], alpha [deg], beta [deg].
CNN_MAE = (0.1, 0.39, 0.34)

#: The TacTip's hemispherical tip radius (mm).
TIP_RADIUS_MM = 20.0
#: The robot abstraction's tap: forward along the sensor axis, then back (mm).
TAP_FORWARD_MM = 10.0
TAP_BACK_MM = 5.0

#: Section III.E: ^B p_W, the work frame in the robot base frame (mm, deg). Its x axis points up.
WORK_FRAME_POSE = (-85.0, -330.0, 70.0, 180.0, -90.0, 0.0)
#: The experiments' target and sensor start poses, work frame (mm, deg).
TARGET_W = (0.0, 200.0, 400.0, 0.0, 0.0, 0.0)
STARTS_W = {
    "start1": (0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    "start2": (0.0, 0.0, 200.0, -150.0, 0.0, 0.0),
    "start3": (0.0, 200.0, 150.0, 45.0, 0.0, 0.0),
}
#: Experiment 1's contact offsets (mm) and angles (deg), 10 trials a cell.
EXP1_OFFSETS_MM = (-30.0, -20.0, -10.0, 0.0, 10.0, 20.0, 30.0)
EXP1_ANGLES_DEG = (-20.0, 0.0, 20.0)
#: The rise of the foam sheet bent over the former for the curved surfaces (mm); the paper gives no length.
SHEET_RISE_MM = 45.0

#: The real-robot results: mean and sd of y_targ (mm) over reached trials.
RESULTS_MM = {
    "exp1": (1.27, 0.51),
    "exp2_planar": (1.18, 1.10),
    "exp2_convex": (5.54, 4.17),
    "exp2_concave": (4.78, 3.35),
    "exp3": (3.05, 3.36),
}
