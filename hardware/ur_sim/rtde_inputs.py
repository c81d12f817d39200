"""How an RTDE input data package changes the simulated controller (the counterpart of :mod:`.rtde_outputs`).

Registers and bit registers are written as sent; the speed slider and the
digital and analog outputs change only where the package's mask says so.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .controller import UrController


def apply_inputs(ctrl: UrController, fields: dict) -> None:
    """Write one package's ``{field name: value}`` into ``ctrl`` (call with its lock held)."""
    for name, value in fields.items():
        if name.startswith("input_int_register_"):
            ctrl.input_int[int(name.rsplit("_", 1)[1])] = int(value)
        elif name.startswith("input_double_register_"):
            ctrl.input_double[int(name.rsplit("_", 1)[1])] = float(value)
        elif name.startswith("input_bit_register_"):
            ctrl.input_bits = _set_bit(ctrl.input_bits, int(name.rsplit("_", 1)[1]), bool(value))
        elif name == "input_bit_registers0_to_31":
            ctrl.input_bits = (ctrl.input_bits & ~0xFFFFFFFF) | int(value)
        elif name == "input_bit_registers32_to_63":
            ctrl.input_bits = (ctrl.input_bits & ~(0xFFFFFFFF << 32)) | (int(value) << 32)
        elif name == "external_force_torque":
            ctrl.external_force_torque = [float(v) for v in value]
    fraction = float(fields.get("speed_slider_fraction", math.nan))
    if fields.get("speed_slider_mask", 0) and math.isfinite(fraction):
        ctrl.speed_fraction = min(max(fraction, 0.0), 1.0)
    for mask_name, value_name, shift in (
        ("standard_digital_output_mask", "standard_digital_output", 0),
        ("configurable_digital_output_mask", "configurable_digital_output", 8),
        ("tool_digital_output_mask", "tool_digital_output", 16),
    ):
        mask = int(fields.get(mask_name, 0)) << shift
        if mask and value_name in fields:
            ctrl.digital_outputs = (ctrl.digital_outputs & ~mask) | ((int(fields[value_name]) << shift) & mask)
    mask = int(fields.get("standard_analog_output_mask", 0))
    for i in range(2):
        key = f"standard_analog_output_{i}"
        if mask & (1 << i) and key in fields:
            ctrl.analog_outputs[i] = float(fields[key])


def _set_bit(bits: int, index: int, value: bool) -> int:
    return bits | (1 << index) if value else bits & ~(1 << index)
