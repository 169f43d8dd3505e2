"""CiA 402's power state machine, both sides, pure: the state a statusword reports, the
controlword a master sends next on its way to OPERATION ENABLED, and what a drive does
with a controlword (the emulated drive's), by the profile's transition table.

The transitions (CiA 402 / IEC 61800-7-201, the numbers the profile gives them):
0 start -> NOT READY TO SWITCH ON, 1 -> SWITCH ON DISABLED (the drive, by itself);
2 shutdown: SWITCH ON DISABLED -> READY TO SWITCH ON; 3 switch on: READY -> SWITCHED ON;
4 enable operation: SWITCHED ON -> OPERATION ENABLED; 5 disable operation: OPERATION
ENABLED -> SWITCHED ON; 6 shutdown: SWITCHED ON -> READY; 7 disable voltage or quick
stop: READY -> SWITCH ON DISABLED; 8 shutdown: OPERATION ENABLED -> READY; 9 disable
voltage: OPERATION ENABLED -> SWITCH ON DISABLED; 10 disable voltage or quick stop:
SWITCHED ON -> SWITCH ON DISABLED; 11 quick stop: OPERATION ENABLED -> QUICK STOP ACTIVE;
12 disable voltage: QUICK STOP ACTIVE -> SWITCH ON DISABLED; 13 a fault: any -> FAULT
REACTION ACTIVE, 14 -> FAULT (the drive, by itself); 15 fault reset (bit 7's rising
edge): FAULT -> SWITCH ON DISABLED; 16 enable operation: QUICK STOP ACTIVE -> OPERATION
ENABLED.  A command is decoded by its mask: shutdown 0x87/0x06, switch on 0x8F/0x07,
enable operation 0x8F/0x0F, disable voltage 0x82/0x00, quick stop 0x86/0x02.
"""

from __future__ import annotations

from enum import IntEnum

from drivectl.protocols.cia402_tables import (
    DISABLE_VOLTAGE,
    ENABLE_OPERATION,
    FAULT_RESET,
    REMOTE,
    SHUTDOWN,
    STATES,
    SWITCH_ON,
    VOLTAGE_ENABLED,
)


class PowerState(IntEnum):
    NOT_READY_TO_SWITCH_ON = 0
    SWITCH_ON_DISABLED = 1
    READY_TO_SWITCH_ON = 2
    SWITCHED_ON = 3
    OPERATION_ENABLED = 4
    QUICK_STOP_ACTIVE = 5
    FAULT_REACTION_ACTIVE = 6
    FAULT = 7


S = PowerState
_MASKS = tuple((PowerState[name], mask, value) for name, (mask, value) in STATES.items())
# the state's bits 0..6 a drive reports (quick stop, bit 5, high where it is not active)
_WORDS = {
    S.NOT_READY_TO_SWITCH_ON: 0x00,
    S.SWITCH_ON_DISABLED: 0x40,
    S.READY_TO_SWITCH_ON: 0x21,
    S.SWITCHED_ON: 0x23,
    S.OPERATION_ENABLED: 0x27,
    S.QUICK_STOP_ACTIVE: 0x07,
    S.FAULT_REACTION_ACTIVE: 0x2F,
    S.FAULT: 0x28,
}


def state_of(statusword: int) -> PowerState | None:
    """The state a statusword reports, or None if it matches none of the profile's."""
    for state, mask, value in _MASKS:
        if statusword & mask == value:
            return state
    return None


def describe(word: int) -> str:
    """A statusword and its state: ``0x0237 (OPERATION ENABLED)``."""
    state = state_of(word)
    name = state.name.replace("_", " ") if state is not None else "no state of the profile"
    return f"0x{word:04X} ({name})"


def statusword(state: PowerState, voltage: bool = True, remote: bool = True) -> int:
    """The statusword a drive in ``state`` sends (with its voltage-enabled and remote bits)."""
    return _WORDS[state] | (VOLTAGE_ENABLED if voltage else 0) | (REMOTE if remote else 0)


def toward_operation(state: PowerState | None, last_controlword: int) -> int:
    """The controlword a master sends next to bring a drive in ``state`` to OPERATION
    ENABLED (``last_controlword``: what it sent before, for the fault reset's edge)."""
    if state is S.FAULT:
        # a rising edge of bit 7: low first if the last word had it high
        return DISABLE_VOLTAGE if last_controlword & FAULT_RESET else FAULT_RESET
    if state is S.SWITCH_ON_DISABLED:
        return SHUTDOWN
    if state is S.READY_TO_SWITCH_ON:
        return SWITCH_ON
    if state is S.SWITCHED_ON or state is S.OPERATION_ENABLED:
        return ENABLE_OPERATION
    # QUICK STOP ACTIVE, the drive's own transitions, an unknown word: voltage off, and
    # up again from SWITCH ON DISABLED
    return DISABLE_VOLTAGE


def _command(controlword: int) -> str:
    """The command a controlword carries, by the profile's masks (fault reset aside)."""
    if controlword & 0x82 == 0x00:
        return "disable_voltage"
    if controlword & 0x86 == 0x02:
        return "quick_stop"
    if controlword & 0x87 == 0x06:
        return "shutdown"
    if controlword & 0x8F == 0x07:
        return "switch_on"
    if controlword & 0x8F == 0x0F:
        return "enable_operation"
    return "none"  # bit 7 set with another command: nothing but the reset edge


# (state, command) -> state, the profile's transitions 2..12 and 16
_TABLE = {
    (S.SWITCH_ON_DISABLED, "shutdown"): S.READY_TO_SWITCH_ON,  # 2
    (S.READY_TO_SWITCH_ON, "switch_on"): S.SWITCHED_ON,  # 3
    (S.READY_TO_SWITCH_ON, "enable_operation"): S.OPERATION_ENABLED,  # 3 then 4
    (S.SWITCHED_ON, "enable_operation"): S.OPERATION_ENABLED,  # 4
    (S.OPERATION_ENABLED, "switch_on"): S.SWITCHED_ON,  # 5
    (S.SWITCHED_ON, "shutdown"): S.READY_TO_SWITCH_ON,  # 6
    (S.READY_TO_SWITCH_ON, "disable_voltage"): S.SWITCH_ON_DISABLED,  # 7
    (S.READY_TO_SWITCH_ON, "quick_stop"): S.SWITCH_ON_DISABLED,  # 7
    (S.OPERATION_ENABLED, "shutdown"): S.READY_TO_SWITCH_ON,  # 8
    (S.OPERATION_ENABLED, "disable_voltage"): S.SWITCH_ON_DISABLED,  # 9
    (S.SWITCHED_ON, "disable_voltage"): S.SWITCH_ON_DISABLED,  # 10
    (S.SWITCHED_ON, "quick_stop"): S.SWITCH_ON_DISABLED,  # 10
    (S.OPERATION_ENABLED, "quick_stop"): S.QUICK_STOP_ACTIVE,  # 11
    (S.QUICK_STOP_ACTIVE, "disable_voltage"): S.SWITCH_ON_DISABLED,  # 12
    (S.QUICK_STOP_ACTIVE, "enable_operation"): S.OPERATION_ENABLED,  # 16
}


def drive_transition(state: PowerState, controlword: int, previous: int) -> PowerState:
    """What a drive in ``state`` does with ``controlword`` (``previous``: the word before
    it, for the fault reset's rising edge): the profile's transition, or ``state``."""
    if state is S.FAULT:
        rising = controlword & FAULT_RESET and not previous & FAULT_RESET
        return S.SWITCH_ON_DISABLED if rising else S.FAULT  # 15
    return _TABLE.get((state, _command(controlword)), state)
