"""What ODrive's firmware defines for CAN Simple, as drivectl uses it: command ids, axis
states, the axis error bits of both generations (0.6's ODrive.Error, 0.5's Axis.Error) and
their names, from the protocol's tables (drive-protocols.md).  Values only.
"""

from __future__ import annotations

import math

FIRMWARES = ("0.6", "0.5")
MAX_NODE_ID = 63
TURN_RAD = 2.0 * math.pi

# command ids (both generations, for the messages drivectl uses)
HEARTBEAT = 0x01
ESTOP = 0x02
SET_AXIS_STATE = 0x07
GET_ENCODER_ESTIMATES = 0x09
SET_CONTROLLER_MODE = 0x0B
SET_INPUT_TORQUE = 0x0E
CLEAR_ERRORS = 0x18
MESSAGES = {
    HEARTBEAT: "Heartbeat",
    ESTOP: "Estop",
    SET_AXIS_STATE: "Set_Axis_State",
    GET_ENCODER_ESTIMATES: "Get_Encoder_Estimates",
    SET_CONTROLLER_MODE: "Set_Controller_Mode",
    SET_INPUT_TORQUE: "Set_Input_Torque",
    CLEAR_ERRORS: "Clear_Errors",
}

IDLE = 1
CLOSED_LOOP_CONTROL = 8
TORQUE_CONTROL = 1
PASSTHROUGH = 1
AXIS_STATES = {
    0: "UNDEFINED",
    1: "IDLE",
    2: "STARTUP_SEQUENCE",
    3: "FULL_CALIBRATION_SEQUENCE",
    4: "MOTOR_CALIBRATION",
    6: "ENCODER_INDEX_SEARCH",
    7: "ENCODER_OFFSET_CALIBRATION",
    8: "CLOSED_LOOP_CONTROL",
}
# axis error bits by generation: 0.6's ODrive.Error, 0.5's Axis.Error
AXIS_ERRORS = {
    "0.6": {
        0x1: "INITIALIZING",
        0x2: "SYSTEM_LEVEL",
        0x4: "TIMING_ERROR",
        0x8: "MISSING_ESTIMATE",
        0x10: "BAD_CONFIG",
        0x20: "DRV_FAULT",
        0x40: "MISSING_INPUT",
        0x100: "DC_BUS_OVER_VOLTAGE",
        0x200: "DC_BUS_UNDER_VOLTAGE",
        0x400: "DC_BUS_OVER_CURRENT",
        0x800: "DC_BUS_OVER_REGEN_CURRENT",
        0x1000: "CURRENT_LIMIT_VIOLATION",
        0x2000: "MOTOR_OVER_TEMP",
        0x4000: "INVERTER_OVER_TEMP",
        0x8000: "VELOCITY_LIMIT_VIOLATION",
        0x10000: "POSITION_LIMIT_VIOLATION",
        0x1000000: "WATCHDOG_TIMER_EXPIRED",
        0x2000000: "ESTOP_REQUESTED",
        0x4000000: "SPINOUT_DETECTED",
        0x8000000: "BRAKE_RESISTOR_DISARMED",
        0x10000000: "THERMISTOR_DISCONNECTED",
        0x40000000: "CALIBRATION_ERROR",
    },
    "0.5": {
        0x1: "INVALID_STATE",
        0x40: "MOTOR_FAILED",
        0x80: "SENSORLESS_ESTIMATOR_FAILED",
        0x100: "ENCODER_FAILED",
        0x200: "CONTROLLER_FAILED",
        0x800: "WATCHDOG_TIMER_EXPIRED",
        0x1000: "MIN_ENDSTOP_PRESSED",
        0x2000: "MAX_ENDSTOP_PRESSED",
        0x4000: "ESTOP_REQUESTED",
        0x20000: "HOMING_WITHOUT_ENDSTOP",
        0x40000: "OVER_TEMP",
        0x80000: "UNKNOWN_POSITION",
    },
}
# 0.5's heartbeat also flags errors of the axis's parts (their codes need other requests)
PART_FLAGS = ("Motor_Error_Flag", "Encoder_Error_Flag", "Controller_Error_Flag")


# the signals read for telemetry, by the name (with its unit) a Reading carries
READING_NAMES = {
    "Bus_Voltage": "bus_voltage_v",
    "Bus_Current": "bus_current_a",
    "Torque_Target": "torque_target_nm",
    "Torque_Estimate": "torque_estimate_nm",
    "Iq_Setpoint": "iq_setpoint_a",
    "Iq_Measured": "iq_measured_a",
}


def axis_state_name(state: int) -> str:
    return AXIS_STATES.get(state, f"state {state}")


def axis_error_names(firmware: str, code: int) -> str:
    """``WATCHDOG_TIMER_EXPIRED | ESTOP_REQUESTED``; unknown bits in hex; ``none`` for 0."""
    if not code:
        return "none"
    table = AXIS_ERRORS[firmware]
    names = [name for bit, name in table.items() if code & bit]
    rest = code & ~sum(bit for bit in table if code & bit)
    if rest:
        names.append(f"0x{rest:X}")
    return " | ".join(names)


def message_ids(node_id: int) -> dict[str, int]:
    return {name: node_id << 5 | cmd for cmd, name in MESSAGES.items()}
