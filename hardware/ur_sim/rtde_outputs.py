"""Getters of every RTDE output field, read off a ``UrController`` and its arm.

The RTDE server packs ``ctrl.read_outputs(names)`` from these; fields the
simulator does not model (currents, temperatures, tool I/O, ...) report fixed,
plausible values of the RTDE guide's type.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

from . import rtde_protocol as proto
from .states import JOINT_RUNNING_MODE, ROBOT_MODE_IDLE, SAFETY_NORMAL

if TYPE_CHECKING:
    from .controller import UrController


def build_output_getters(ctrl: UrController) -> dict[str, Callable[[], object]]:
    """``{field name: () -> value}`` for every name in ``rtde_protocol.OUTPUT_FIELDS``."""
    g = {**_motion_getters(ctrl), **_status_getters(ctrl)}
    for i in range(proto.N_INT_REGISTERS):
        g[f"output_int_register_{i}"] = lambda i=i: ctrl.output_int[i]
        g[f"input_int_register_{i}"] = lambda i=i: ctrl.input_int[i]
    for i in range(proto.N_DOUBLE_REGISTERS):
        g[f"output_double_register_{i}"] = lambda i=i: ctrl.output_double[i]
        g[f"input_double_register_{i}"] = lambda i=i: ctrl.input_double[i]
    for i in range(64, proto.N_BIT_REGISTERS):
        g[f"output_bit_register_{i}"] = lambda i=i: bool(ctrl.output_bits >> i & 1)
        g[f"input_bit_register_{i}"] = lambda i=i: bool(ctrl.input_bits >> i & 1)
    defaults = {"DOUBLE": 0.0, "UINT8": 0, "UINT32": 0, "UINT64": 0, "INT32": 0, "BOOL": False}
    for name, rtde_type in proto.OUTPUT_FIELDS.items():
        if name not in g:
            if rtde_type in proto.VECTOR_LENGTHS:
                value = [0.0 if rtde_type.endswith("D") else 0] * proto.VECTOR_LENGTHS[rtde_type]
            else:
                value = defaults[rtde_type]
            g[name] = lambda value=value: value
    return g


def _motion_getters(ctrl: UrController) -> dict[str, Callable[[], object]]:
    """The arm's joints, TCP and forces (modelled or fixed)."""
    arm = ctrl.arm
    zeros6 = [0.0] * 6
    return {
        "timestamp": lambda: ctrl.time,
        "target_q": arm.q,
        "target_qd": arm.qd,
        "target_qdd": lambda: zeros6,
        "target_current": lambda: zeros6,
        "target_moment": lambda: zeros6,
        "actual_q": arm.q,
        "actual_qd": arm.qd,
        "actual_qdd": lambda: zeros6,
        "actual_current": lambda: zeros6,
        "actual_moment": lambda: zeros6,
        "joint_control_output": lambda: zeros6,
        "actual_TCP_pose": arm.tcp_pose,
        "actual_TCP_speed": arm.tcp_speed,
        "actual_TCP_force": ctrl.tcp_force,
        "target_TCP_pose": arm.tcp_pose,
        "target_TCP_speed": arm.tcp_speed,
        "elbow_position": arm.elbow_position,
        "elbow_velocity": lambda: [0.0, 0.0, 0.0],
        "tcp_force_scalar": lambda: math.sqrt(sum(f * f for f in ctrl.tcp_force()[:3])),
        "ft_raw_wrench": ctrl.tcp_force,
    }


def _status_getters(ctrl: UrController) -> dict[str, Callable[[], object]]:
    """Modes, status bits, electrical values, payload and I/O."""
    return {
        "actual_digital_input_bits": lambda: ctrl.digital_inputs,
        "joint_temperatures": lambda: [30.0] * 6,
        "actual_execution_time": lambda: 0.1,
        "robot_mode": lambda: ctrl.robot_mode,
        "joint_mode": lambda: [JOINT_RUNNING_MODE] * 6,
        "safety_mode": lambda: ctrl.safety_mode,
        "safety_status": lambda: ctrl.safety_mode,
        "actual_tool_accelerometer": lambda: [0.0, 0.0, 9.81],
        "speed_scaling": lambda: 0.0 if ctrl.safety_mode != SAFETY_NORMAL else 1.0,
        "target_speed_fraction": lambda: ctrl.speed_fraction,
        "actual_momentum": lambda: 0.0,
        "actual_main_voltage": lambda: 48.0,
        "actual_robot_voltage": lambda: 48.0 if ctrl.robot_mode >= ROBOT_MODE_IDLE else 0.0,
        "actual_robot_current": lambda: 0.5 if ctrl.robot_mode >= ROBOT_MODE_IDLE else 0.0,
        "actual_joint_voltage": lambda: [48.0] * 6,
        "actual_digital_output_bits": lambda: ctrl.digital_outputs,
        "runtime_state": lambda: ctrl.runtime_state,
        "robot_status_bits": ctrl.robot_status_bits,
        "safety_status_bits": ctrl.safety_status_bits,
        "standard_analog_output0": lambda: ctrl.analog_outputs[0],
        "standard_analog_output1": lambda: ctrl.analog_outputs[1],
        "payload": lambda: ctrl.payload_mass,
        "payload_cog": lambda: ctrl.payload_cog,
        "payload_inertia": lambda: ctrl.payload_inertia,
        "tool_output_voltage": lambda: 0,
        "tool_temperature": lambda: 30.0,
        "output_bit_registers0_to_31": lambda: ctrl.output_bits & 0xFFFFFFFF,
        "output_bit_registers32_to_63": lambda: (ctrl.output_bits >> 32) & 0xFFFFFFFF,
        "input_bit_registers0_to_31": lambda: ctrl.input_bits & 0xFFFFFFFF,
        "input_bit_registers32_to_63": lambda: (ctrl.input_bits >> 32) & 0xFFFFFFFF,
    }
