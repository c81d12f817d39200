"""The commands of ur_rtde's control script (its ``process_cmd``), by the number the client writes.

Each command is ``fn(program, ctrl)``: it reads its arguments from the input
registers and writes its results to the output registers through the
:class:`~.control_script.RtdeControlProgram`'s register accessors, and returns
None (done now), a :data:`~.program.Waiter` (done later) or False (no inverse
kinematics solution: a script error).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from . import kinematics as kin
from .urscript import DEFAULT_STOP_DECELERATION


def movej(prog, ctrl):
    q = prog.read_floats(ctrl, 0)
    return prog.start_motion(ctrl, lambda: ctrl.arm.move_joint(q, prog.read_float(ctrl, 6), prog.read_float(ctrl, 7)))


def movej_ik(prog, ctrl):
    q = ctrl.arm.inverse_kinematics(prog.read_floats(ctrl, 0))
    if q is None:
        return False
    return prog.start_motion(ctrl, lambda: ctrl.arm.move_joint(q, prog.read_float(ctrl, 6), prog.read_float(ctrl, 7)))


def movel(prog, ctrl):
    pose = prog.read_floats(ctrl, 0)
    return prog.start_motion(
        ctrl, lambda: ctrl.arm.move_linear(pose, prog.read_float(ctrl, 6), prog.read_float(ctrl, 7))
    )


def movel_fk(prog, ctrl):
    pose = ctrl.arm.forward_kinematics(prog.read_floats(ctrl, 0))
    return prog.start_motion(
        ctrl, lambda: ctrl.arm.move_linear(pose, prog.read_float(ctrl, 6), prog.read_float(ctrl, 7))
    )


def force_mode(prog, ctrl):
    prog.in_force_mode = True


def force_mode_stop(prog, ctrl):
    prog.in_force_mode = False
    ctrl.arm.stop(DEFAULT_STOP_DECELERATION)


def zero_ft_sensor(prog, ctrl):
    raw = ctrl.external_force_torque if ctrl.external_ft_enabled else ctrl.arm.tcp_force()
    ctrl.ft_zero = list(raw)


def speedj(prog, ctrl):
    ctrl.arm.speed_joint(prog.read_floats(ctrl, 0), prog.read_float(ctrl, 6))


def speedl(prog, ctrl):
    ctrl.arm.speed_linear(prog.read_floats(ctrl, 0), prog.read_float(ctrl, 6))


def servoj(prog, ctrl):
    ctrl.arm.servo_joint(prog.read_floats(ctrl, 0), prog.read_float(ctrl, 8))


def servoc(prog, ctrl):
    ctrl.arm.move_linear(prog.read_floats(ctrl, 0), prog.read_float(ctrl, 6), prog.read_float(ctrl, 7))


def speed_stop(prog, ctrl):
    ctrl.arm.stop(prog.read_float(ctrl, 0))
    return lambda: not ctrl.arm.is_moving()


def set_payload(prog, ctrl):
    ctrl.payload_mass = prog.read_float(ctrl, 0)
    cog = prog.read_floats(ctrl, 1, 3)
    if any(cog):
        ctrl.payload_cog = cog


def teach_mode(prog, ctrl):
    prog.teach_mode = True


def end_teach_mode(prog, ctrl):
    prog.teach_mode = False


def servol(prog, ctrl):
    ctrl.arm.servo_pose(prog.read_floats(ctrl, 0), prog.read_float(ctrl, 8))


def tool_contact(prog, ctrl):
    prog.write_int(ctrl, 1, 0)


def get_steptime(prog, ctrl):
    prog.write_floats(ctrl, 0, [ctrl.period])


def joint_history(prog, ctrl):
    steps = max(0, min(prog.read_int(ctrl, 1), len(ctrl.joint_history) - 1))
    prog.write_floats(ctrl, 0, ctrl.joint_history[steps] if ctrl.joint_history else ctrl.arm.q())


def target_waypoint(prog, ctrl):
    prog.write_floats(ctrl, 0, ctrl.arm.tcp_pose())


def set_tcp(prog, ctrl):
    ctrl.arm.set_tcp(prog.read_floats(ctrl, 0))


def ik_args(prog, ctrl):
    q = ctrl.arm.inverse_kinematics(prog.read_floats(ctrl, 0), prog.read_floats(ctrl, 6))
    if q is None:
        return False
    prog.write_floats(ctrl, 0, q)


def protective_stop(prog, ctrl):
    ctrl.trigger_protective_stop("protective_stop() called by the program")


def set_watchdog(prog, ctrl):
    register = f"input_int_register_{prog.int_offset}"
    ctrl.set_watchdog(register, prog.read_float(ctrl, 0))


def pose_within_limits(prog, ctrl):
    prog.write_int(ctrl, 1, 1 if ctrl.arm.within_limits(prog.read_floats(ctrl, 0)) else 0)


def joints_within_limits(prog, ctrl):
    pose = ctrl.arm.forward_kinematics(prog.read_floats(ctrl, 0))
    prog.write_int(ctrl, 1, 1 if ctrl.arm.within_limits(pose) else 0)


def joint_torques(prog, ctrl):
    prog.write_floats(ctrl, 0, [0.0] * 6)


def pose_trans(prog, ctrl):
    prog.write_floats(ctrl, 0, kin.pose_trans(prog.read_floats(ctrl, 0), prog.read_floats(ctrl, 6)))


def get_tcp_offset(prog, ctrl):
    prog.write_floats(ctrl, 0, ctrl.arm.tcp_offset())


def jog_start(prog, ctrl):
    speed = np.array(prog.read_floats(ctrl, 0))
    feature = int(prog.read_float(ctrl, 6))
    if feature == 1:
        frame = kin.rotvec_to_matrix(ctrl.arm.tcp_pose()[3:])
    elif feature == 2:
        frame = kin.rotvec_to_matrix(prog.read_floats(ctrl, 8)[3:])
    else:
        frame = np.eye(3)
    twist = np.concatenate([frame @ speed[:3], frame @ speed[3:]])
    ctrl.arm.speed_linear(twist.tolist(), prog.read_float(ctrl, 7))


def jog_stop(prog, ctrl):
    ctrl.arm.stop(1.2)
    return lambda: not ctrl.arm.is_moving()


def fk_default(prog, ctrl):
    prog.write_floats(ctrl, 0, ctrl.arm.forward_kinematics())


def fk_args(prog, ctrl):
    prog.write_floats(ctrl, 0, ctrl.arm.forward_kinematics(prog.read_floats(ctrl, 0), prog.read_floats(ctrl, 6)))


def ik_default(prog, ctrl):
    q = ctrl.arm.inverse_kinematics(prog.read_floats(ctrl, 0))
    if q is None:
        return False
    prog.write_floats(ctrl, 0, q)


def is_steady(prog, ctrl):
    prog.write_int(ctrl, 1, 0 if ctrl.arm.is_moving() else 1)


def freedrive(prog, ctrl):
    prog.freedrive = True


def end_freedrive(prog, ctrl):
    prog.freedrive = False


def freedrive_status(prog, ctrl):
    prog.write_int(ctrl, 1, 1 if prog.freedrive else 0)


def ft_input_enable(prog, ctrl):
    ctrl.external_ft_enabled = prog.read_int(ctrl, 1) == 1


def flange_pose(prog, ctrl):
    prog.write_floats(ctrl, 0, ctrl.arm.flange_pose())


def ik_has_solution_default(prog, ctrl):
    prog.write_int(ctrl, 1, 1 if ctrl.arm.inverse_kinematics(prog.read_floats(ctrl, 0)) is not None else 0)


def ik_has_solution_args(prog, ctrl):
    q = ctrl.arm.inverse_kinematics(prog.read_floats(ctrl, 0), prog.read_floats(ctrl, 6))
    prog.write_int(ctrl, 1, 1 if q is not None else 0)


def start_contact(prog, ctrl):
    prog.contact_detection = True


def stop_contact(prog, ctrl):
    prog.contact_detection = False
    prog.write_int(ctrl, 1, 0)


def read_contact(prog, ctrl):
    prog.write_int(ctrl, 1, 0)


def set_target_payload(prog, ctrl):
    ctrl.payload_mass = prog.read_float(ctrl, 0)
    ctrl.payload_cog = prog.read_floats(ctrl, 1, 3)
    ctrl.payload_inertia = prog.read_floats(ctrl, 4, 6)


def noop(prog, ctrl):
    return None


def stop_script(prog, ctrl):
    ctrl.log("Received stop script!")


def stop_motion(prog, ctrl):
    return prog.stop_motion(ctrl)


def move_path(prog, ctrl):
    return prog.move_path(ctrl)


#: ``process_cmd``'s command numbers (ur_rtde 1.6.5's ``rtde_control.script``) and what runs each.
COMMANDS: dict[int, Callable] = {
    1: movej,
    2: movej_ik,
    3: movel,
    4: movel_fk,
    6: force_mode,
    7: force_mode_stop,
    8: zero_ft_sensor,
    9: speedj,
    10: speedl,
    11: servoj,
    12: servoc,
    15: speed_stop,
    16: speed_stop,
    17: set_payload,
    18: teach_mode,
    19: end_teach_mode,
    20: noop,
    21: noop,
    24: servol,
    25: tool_contact,
    26: get_steptime,
    27: joint_history,
    28: target_waypoint,
    29: set_tcp,
    30: ik_args,
    31: protective_stop,
    33: stop_motion,
    34: stop_motion,
    35: set_watchdog,
    36: pose_within_limits,
    37: joints_within_limits,
    38: joint_torques,
    39: pose_trans,
    40: get_tcp_offset,
    41: jog_start,
    42: jog_stop,
    43: fk_default,
    44: fk_args,
    45: move_path,
    46: ik_default,
    47: is_steady,
    52: freedrive,
    53: end_freedrive,
    54: freedrive_status,
    56: ft_input_enable,
    57: ft_input_enable,
    58: flange_pose,
    59: noop,
    60: ik_has_solution_default,
    61: ik_has_solution_args,
    62: start_contact,
    63: stop_contact,
    64: read_contact,
    65: set_target_payload,
    255: stop_script,
}
