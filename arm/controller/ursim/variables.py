"""The one table of RTDE variable names and types the simulated controller knows.

Output variables (controller -> client) and input variables (client -> controller) are listed
with their RTDE type names, the names a UR controller announces in its setup replies. The
client decodes data packages with its own type table, so the types here follow UR's RTDE guide
and the ur_rtde client's table: six-double vectors, three-double vectors (accelerometer,
payload centre of gravity, elbow position and velocity) and six-int32 vectors (joint modes).
"""

from __future__ import annotations

import struct

# RTDE type name -> (struct format without byte order, number of scalar values)
TYPE_FORMATS: dict[str, tuple[str, int]] = {
    "BOOL": ("?", 1),
    "UINT8": ("B", 1),
    "UINT32": ("I", 1),
    "UINT64": ("Q", 1),
    "INT32": ("i", 1),
    "DOUBLE": ("d", 1),
    "VECTOR3D": ("ddd", 3),
    "VECTOR6D": ("dddddd", 6),
    "VECTOR6INT32": ("iiiiii", 6),
    "VECTOR6UINT32": ("IIIIII", 6),
}

_OUTPUT_FIXED: dict[str, str] = {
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
    "actual_current_as_torque": "VECTOR6D",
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
    "tool_mode": "UINT32",
    "tool_analog_input_types": "UINT32",
    "tool_analog_input0": "DOUBLE",
    "tool_analog_input1": "DOUBLE",
    "tool_output_voltage": "INT32",
    "tool_output_current": "DOUBLE",
    "tool_temperature": "DOUBLE",
    "tcp_force_scalar": "DOUBLE",
    "output_bit_registers0_to_31": "UINT32",
    "output_bit_registers32_to_63": "UINT32",
    "input_bit_registers0_to_31": "UINT32",
    "input_bit_registers32_to_63": "UINT32",
    "ft_raw_wrench": "VECTOR6D",
    "payload": "DOUBLE",
    "payload_cog": "VECTOR3D",
    "payload_inertia": "VECTOR6D",
    "script_control_line": "UINT32",
}

_INPUT_FIXED: dict[str, str] = {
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
    "input_bit_registers0_to_31": "UINT32",
    "input_bit_registers32_to_63": "UINT32",
    "external_force_torque": "VECTOR6D",
}

N_REGISTERS = 48  # general purpose int and double registers 0..47 (24..47 are the upper range)


def _register_names(direction: str) -> dict[str, str]:
    names = {}
    for i in range(N_REGISTERS):
        names[f"{direction}_int_register_{i}"] = "INT32"
        names[f"{direction}_double_register_{i}"] = "DOUBLE"
    for i in range(64, 128):
        names[f"{direction}_bit_register_{i}"] = "BOOL"
    return names


OUTPUT_TYPES: dict[str, str] = {
    **_OUTPUT_FIXED,
    **_register_names("output"),
    **_register_names("input"),
}
"""Every variable a client may subscribe to in an output recipe, with its RTDE type."""

INPUT_TYPES: dict[str, str] = {**_INPUT_FIXED, **_register_names("input")}
"""Every variable a client may write through an input recipe, with its RTDE type."""


def recipe_struct(types: list[str]) -> struct.Struct:
    """The big-endian struct of a data package body after the recipe id byte.

    Args:
        types: RTDE type names, in recipe order.
    """
    return struct.Struct(">" + "".join(TYPE_FORMATS[t][0] for t in types))


def group_values(types: list[str], flat: tuple) -> list:
    """Regroup the flat unpacked scalars of a package into one value per variable."""
    values: list = []
    i = 0
    for t in types:
        n = TYPE_FORMATS[t][1]
        values.append(flat[i] if n == 1 else tuple(flat[i : i + n]))
        i += n
    return values
