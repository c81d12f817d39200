"""RTDE wire format (protocol version 2): headers, data types, field tables, codecs.

Every RTDE message is a 3-byte big-endian header ``>HB`` (total size including the
header, message type byte) followed by a big-endian payload.  This module knows
nothing about sockets, so the framing and the (un)packing can be unit-tested
against hand-written bytes.  Field names and types follow UR's RTDE guide
(PolyScope 5.x); they are also what ur_rtde's ``RobotState`` decodes, so a type
mismatch here would shift every later field of a data package on the client side.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

HEADER = struct.Struct(">HB")
HEADER_SIZE = HEADER.size
MAX_MESSAGE_SIZE = 0xFFFF

PROTOCOL_VERSION = 2

# Message types (ASCII letters in UR's guide).
REQUEST_PROTOCOL_VERSION = ord("V")
GET_URCONTROL_VERSION = ord("v")
TEXT_MESSAGE = ord("M")
DATA_PACKAGE = ord("U")
CONTROL_PACKAGE_SETUP_OUTPUTS = ord("O")
CONTROL_PACKAGE_SETUP_INPUTS = ord("I")
CONTROL_PACKAGE_START = ord("S")
CONTROL_PACKAGE_PAUSE = ord("P")

MESSAGE_TYPES = frozenset(
    {
        REQUEST_PROTOCOL_VERSION,
        GET_URCONTROL_VERSION,
        TEXT_MESSAGE,
        DATA_PACKAGE,
        CONTROL_PACKAGE_SETUP_OUTPUTS,
        CONTROL_PACKAGE_SETUP_INPUTS,
        CONTROL_PACKAGE_START,
        CONTROL_PACKAGE_PAUSE,
    }
)

# Text message warning levels.
EXCEPTION_MESSAGE = 0
ERROR_MESSAGE = 1
WARNING_MESSAGE = 2
INFO_MESSAGE = 3

NOT_FOUND = "NOT_FOUND"
IN_USE = "IN_USE"

# RTDE type name -> struct format (without byte-order prefix).
TYPE_FORMATS: dict[str, str] = {
    "BOOL": "?",
    "UINT8": "B",
    "UINT32": "I",
    "UINT64": "Q",
    "INT32": "i",
    "DOUBLE": "d",
    "VECTOR3D": "3d",
    "VECTOR6D": "6d",
    "VECTOR6INT32": "6i",
    "VECTOR6UINT32": "6I",
}
VECTOR_LENGTHS = {"VECTOR3D": 3, "VECTOR6D": 6, "VECTOR6INT32": 6, "VECTOR6UINT32": 6}

N_INT_REGISTERS = 48
N_DOUBLE_REGISTERS = 48
N_BIT_REGISTERS = 128


class ProtocolError(ValueError):
    """A message that does not follow the RTDE wire format."""


def _register_fields(prefix: str) -> dict[str, str]:
    fields = {
        f"{prefix}_bit_registers0_to_31": "UINT32",
        f"{prefix}_bit_registers32_to_63": "UINT32",
    }
    fields.update({f"{prefix}_bit_register_{i}": "BOOL" for i in range(64, N_BIT_REGISTERS)})
    fields.update({f"{prefix}_int_register_{i}": "INT32" for i in range(N_INT_REGISTERS)})
    fields.update({f"{prefix}_double_register_{i}": "DOUBLE" for i in range(N_DOUBLE_REGISTERS)})
    return fields


OUTPUT_FIELDS: dict[str, str] = {
    "timestamp": "DOUBLE",
    "target_q": "VECTOR6D",
    "target_qd": "VECTOR6D",
    "target_qdd": "VECTOR6D",
    "target_current": "VECTOR6D",
    "target_moment": "VECTOR6D",
    "actual_q": "VECTOR6D",
    "actual_qd": "VECTOR6D",
    "actual_qdd": "VECTOR6D",
    "actual_current": "VECTOR6D",
    "actual_moment": "VECTOR6D",
    "joint_control_output": "VECTOR6D",
    "actual_TCP_pose": "VECTOR6D",
    "actual_TCP_speed": "VECTOR6D",
    "actual_TCP_force": "VECTOR6D",
    "target_TCP_pose": "VECTOR6D",
    "target_TCP_speed": "VECTOR6D",
    "actual_digital_input_bits": "UINT64",
    "joint_temperatures": "VECTOR6D",
    "actual_execution_time": "DOUBLE",
    "robot_mode": "INT32",
    "joint_mode": "VECTOR6INT32",
    "safety_mode": "INT32",
    "safety_status": "INT32",
    "actual_tool_accelerometer": "VECTOR3D",
    "speed_scaling": "DOUBLE",
    "target_speed_fraction": "DOUBLE",
    "actual_momentum": "DOUBLE",
    "actual_main_voltage": "DOUBLE",
    "actual_robot_voltage": "DOUBLE",
    "actual_robot_current": "DOUBLE",
    "actual_joint_voltage": "VECTOR6D",
    "actual_digital_output_bits": "UINT64",
    "runtime_state": "UINT32",
    "elbow_position": "VECTOR3D",
    "elbow_velocity": "VECTOR3D",
    "robot_status_bits": "UINT32",
    "safety_status_bits": "UINT32",
    "analog_io_types": "UINT32",
    "standard_analog_input0": "DOUBLE",
    "standard_analog_input1": "DOUBLE",
    "standard_analog_output0": "DOUBLE",
    "standard_analog_output1": "DOUBLE",
    "io_current": "DOUBLE",
    "euromap67_input_bits": "UINT32",
    "euromap67_output_bits": "UINT32",
    "euromap67_24V_voltage": "DOUBLE",
    "euromap67_24V_current": "DOUBLE",
    "tool_mode": "UINT32",
    "tool_analog_input_types": "UINT32",
    "tool_analog_input0": "DOUBLE",
    "tool_analog_input1": "DOUBLE",
    "tool_output_voltage": "INT32",
    "tool_output_current": "DOUBLE",
    "tool_temperature": "DOUBLE",
    "tcp_force_scalar": "DOUBLE",
    "tool_output_mode": "UINT8",
    "tool_digital_output0_mode": "UINT8",
    "tool_digital_output1_mode": "UINT8",
    "payload": "DOUBLE",
    "payload_cog": "VECTOR3D",
    "payload_inertia": "VECTOR6D",
    "script_control_line": "UINT32",
    "ft_raw_wrench": "VECTOR6D",
    "joint_position_deviation_ratio": "DOUBLE",
    "collision_detection_ratio": "DOUBLE",
    "time_scale_source": "UINT32",
}
OUTPUT_FIELDS.update(_register_fields("output"))
# The controller also lets clients read back the input registers.
OUTPUT_FIELDS.update(_register_fields("input"))

INPUT_FIELDS: dict[str, str] = {
    "speed_slider_mask": "UINT32",
    "speed_slider_fraction": "DOUBLE",
    "standard_digital_output_mask": "UINT8",
    "standard_digital_output": "UINT8",
    "configurable_digital_output_mask": "UINT8",
    "configurable_digital_output": "UINT8",
    "tool_digital_output_mask": "UINT8",
    "tool_digital_output": "UINT8",
    "standard_analog_output_mask": "UINT8",
    "standard_analog_output_type": "UINT8",
    "standard_analog_output_0": "DOUBLE",
    "standard_analog_output_1": "DOUBLE",
    "external_force_torque": "VECTOR6D",
}
INPUT_FIELDS.update(_register_fields("input"))


def pack_message(msg_type: int, payload: bytes = b"") -> bytes:
    """Frame ``payload`` with the ``>HB`` header (size counts the header)."""
    size = HEADER_SIZE + len(payload)
    if size > MAX_MESSAGE_SIZE:
        raise ProtocolError(f"message of {size} bytes exceeds the 16-bit size field")
    return HEADER.pack(size, msg_type) + payload


def unpack_header(data: bytes) -> tuple[int, int]:
    """Return ``(size, type)`` of a header; refuse sizes smaller than the header itself."""
    if len(data) < HEADER_SIZE:
        raise ProtocolError("truncated header")
    size, msg_type = HEADER.unpack_from(data)
    if size < HEADER_SIZE:
        raise ProtocolError(f"header size {size} is smaller than the header")
    return size, msg_type


def split_messages(buffer: bytearray) -> list[tuple[int, bytes]]:
    """Remove and return every complete ``(type, payload)`` at the front of ``buffer``.

    Raises ProtocolError on a header whose size field is impossible; an incomplete
    trailing message is left in the buffer for the next read.
    """
    messages = []
    while len(buffer) >= HEADER_SIZE:
        size, msg_type = unpack_header(bytes(buffer[:HEADER_SIZE]))
        if len(buffer) < size:
            break
        messages.append((msg_type, bytes(buffer[HEADER_SIZE:size])))
        del buffer[:size]
    return messages


def struct_for_types(types: Sequence[str]) -> struct.Struct:
    """One big-endian struct for a recipe's type list."""
    try:
        return struct.Struct(">" + "".join(TYPE_FORMATS[t] for t in types))
    except KeyError as exc:
        raise ProtocolError(f"unknown RTDE type {exc.args[0]!r}") from None


def recipe_payload_size(types: Sequence[str]) -> int:
    """Bytes of a data package payload (recipe id included) for a recipe of ``types``."""
    return 1 + struct_for_types(types).size


def _flatten(types: Sequence[str], values: Sequence) -> list:
    flat: list = []
    for rtde_type, value in zip(types, values, strict=True):
        if rtde_type in VECTOR_LENGTHS:
            if len(value) != VECTOR_LENGTHS[rtde_type]:
                raise ProtocolError(f"{rtde_type} needs {VECTOR_LENGTHS[rtde_type]} values")
            flat.extend(value)
        else:
            flat.append(value)
    return flat


def _group(types: Sequence[str], flat: Sequence) -> list:
    values: list = []
    i = 0
    for rtde_type in types:
        n = VECTOR_LENGTHS.get(rtde_type, 1)
        values.append(list(flat[i : i + n]) if n > 1 else flat[i])
        i += n
    return values


@dataclass
class Recipe:
    """A set-up recipe: its id, field names, RTDE types and precompiled struct."""

    recipe_id: int
    names: tuple[str, ...]
    types: tuple[str, ...]
    frequency: float = 0.0

    def __post_init__(self) -> None:
        self._struct = struct_for_types(self.types)

    @property
    def payload_size(self) -> int:
        """Bytes of a data package payload for this recipe, recipe id included."""
        return 1 + self._struct.size

    def pack(self, values: Sequence) -> bytes:
        """Data package payload: recipe id then the values in recipe order."""
        return bytes([self.recipe_id]) + self._struct.pack(*_flatten(self.types, values))

    def unpack(self, payload: bytes) -> list:
        """Values of a data package payload that starts with this recipe's id."""
        if len(payload) != self.payload_size:
            raise ProtocolError(
                f"data package for recipe {self.recipe_id} has {len(payload)} bytes, expected {self.payload_size}"
            )
        if payload[0] != self.recipe_id:
            raise ProtocolError(f"recipe id {payload[0]} does not match {self.recipe_id}")
        return _group(self.types, self._struct.unpack_from(payload, 1))


def parse_names(text: bytes) -> list[str]:
    """Comma-separated variable names; ur_rtde sends a trailing comma, so drop empty items."""
    try:
        decoded = text.decode("ascii")
    except UnicodeDecodeError:
        raise ProtocolError("variable names are not ASCII") from None
    return [name.strip() for name in decoded.split(",") if name.strip()]


def decode_protocol_request(payload: bytes) -> int:
    """Version number asked for by a V message (uint16)."""
    if len(payload) != 2:
        raise ProtocolError("protocol version request needs a uint16")
    return struct.unpack(">H", payload)[0]


def encode_bool_reply(accepted: bool) -> bytes:
    """Payload of the V, S and P replies: one uint8, 1 for accepted."""
    return bytes([1 if accepted else 0])


def encode_controller_version(major: int, minor: int, bugfix: int, build: int) -> bytes:
    """Payload of the v reply: four uint32."""
    return struct.pack(">IIII", major, minor, bugfix, build)


def decode_output_setup(payload: bytes) -> tuple[float, list[str]]:
    """Frequency (double) and variable names of an O message."""
    if len(payload) < 8:
        raise ProtocolError("output setup needs a frequency")
    (frequency,) = struct.unpack_from(">d", payload)
    return frequency, parse_names(payload[8:])


def decode_input_setup(payload: bytes) -> list[str]:
    """Variable names of an I message."""
    return parse_names(payload)


def encode_setup_reply(recipe_id: int, types: Iterable[str]) -> bytes:
    """Payload of the O / I replies: recipe id then comma-separated types."""
    return bytes([recipe_id & 0xFF]) + ",".join(types).encode("ascii")


def encode_text_message(message: str, source: str = "ur_sim", level: int = INFO_MESSAGE) -> bytes:
    """Payload of an M message: length-prefixed message and source, then the level."""
    msg = message.encode("utf-8")[:255]
    src = source.encode("utf-8")[:255]
    return bytes([len(msg)]) + msg + bytes([len(src)]) + src + bytes([level])


def decode_text_message(payload: bytes) -> tuple[str, str, int]:
    """(message, source, level) of an M message."""
    try:
        n = payload[0]
        msg = payload[1 : 1 + n]
        m = payload[1 + n]
        src = payload[2 + n : 2 + n + m]
        level = payload[2 + n + m]
    except IndexError:
        raise ProtocolError("truncated text message") from None
    if len(msg) != n or len(src) != m:
        raise ProtocolError("truncated text message")
    return msg.decode("utf-8", "replace"), src.decode("utf-8", "replace"), level
