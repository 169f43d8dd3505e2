"""drivectl's own wire profile: typed messages <-> frames, compiled once from the DBC.

CAN id = base id + node id (node 1..127, as CANopen's 0x180 + node does).
The DBC carries node 1's ids; the bases are those ids minus 1.  Each endpoint
(controller, drive emulator, host) makes its own ``DrivectlProfile`` so its
counters are its own.  The profile is pure: text in, values and bytes out.
"""

from __future__ import annotations

from collections import Counter
from typing import Any, NamedTuple

import cantools

from drivectl.codec.e2e import E2EReceiver, E2ESender, Reason
from drivectl.codec.layout import MessageLayout, compile_message
from drivectl.errors import FrameError

DBC_NODE = 1
LATCH_MODES = ("lockstep", "next_sample", "on_receipt", "unknown")


class DriveFeedback(NamedTuple):
    velocity_rad_s: float
    enabled: bool
    drive_fault: bool
    watchdog_tripped: bool
    torque_limited: bool
    input_delay_samples: int
    latch_mode: int  # index into LATCH_MODES


class TorqueCommand(NamedTuple):
    torque_nm: float
    enable: bool


class Setpoint(NamedTuple):
    velocity_rad_s: float
    enable_request: bool
    fault_reset: bool


class ControllerStatus(NamedTuple):
    state: int
    fault_code: int
    a_hat: float
    b_hat: float
    d_hat: float
    adapting: bool
    frozen: bool
    saturated: bool
    fallback: bool


# typed field -> DBC signal name
FIELDS: dict[str, dict[str, str]] = {
    "DriveFeedback": {
        "velocity_rad_s": "Velocity",
        "enabled": "Enabled",
        "drive_fault": "DriveFault",
        "watchdog_tripped": "WatchdogTripped",
        "torque_limited": "TorqueLimited",
        "input_delay_samples": "InputDelaySamples",
        "latch_mode": "LatchMode",
    },
    "TorqueCommand": {"torque_nm": "Torque", "enable": "Enable"},
    "Setpoint": {
        "velocity_rad_s": "VelocityRef",
        "enable_request": "EnableRequest",
        "fault_reset": "FaultReset",
    },
    "ControllerStatus": {
        "state": "State",
        "fault_code": "FaultCode",
        "a_hat": "AHat",
        "b_hat": "BHat",
        "d_hat": "DHat",
        "adapting": "Adapting",
        "frozen": "Frozen",
        "saturated": "Saturated",
        "fallback": "Fallback",
    },
}


class _Map:
    """Field order of a typed message inside its layout's signal list."""

    __slots__ = ("indices", "layout", "width")

    def __init__(self, layout: MessageLayout, fields: dict[str, str]) -> None:
        self.layout = layout
        self.indices = tuple(layout.index(sig) for sig in fields.values())
        self.width = len(layout.signals)

    def to_values(self, msg: tuple[Any, ...]) -> list[float]:
        values: list[float] = [0.0] * self.width
        for i, v in zip(self.indices, msg, strict=True):
            values[i] = v
        return values


def compile_dbc(dbc_text: str) -> dict[str, MessageLayout]:
    try:
        db = cantools.database.load_string(dbc_text, database_format="dbc")
    except Exception as exc:  # cantools raises several kinds
        raise FrameError(f"Expected a valid DBC file, but got: {exc}") from None
    if not isinstance(db, cantools.database.can.Database):
        raise FrameError(f"Expected a CAN database, but got {type(db).__name__}.")
    layouts = {m.name: compile_message(m) for m in db.messages}
    for name in FIELDS:
        if name not in layouts:
            raise FrameError(f'Expected message "{name}" in the DBC, but it is missing.')
    return layouts


class DrivectlProfile:
    """Encode and decode the four messages of one node; counts rejections by reason."""

    name = "drivectl"

    def __init__(
        self, layouts: dict[str, MessageLayout], node_id: int, max_counter_delta: int = 3
    ) -> None:
        if not 1 <= node_id <= 127:
            raise ValueError(f"node id must be in 1..127, got {node_id!r}")
        self.node_id = node_id
        self.ids = {name: layouts[name].frame_id - DBC_NODE + node_id for name in FIELDS}
        self.feedback_id = self.ids["DriveFeedback"]
        self.command_id = self.ids["TorqueCommand"]
        self.status_id = self.ids["ControllerStatus"]
        self.setpoint_id = self.ids["Setpoint"]
        self._maps = {name: _Map(layouts[name], FIELDS[name]) for name in FIELDS}
        self._fb_rx = E2EReceiver(layouts["DriveFeedback"], self.feedback_id, max_counter_delta)
        self._sp_rx = E2EReceiver(layouts["Setpoint"], self.setpoint_id, max_counter_delta)
        self._cmd_rx = E2EReceiver(layouts["TorqueCommand"], self.command_id, max_counter_delta)
        self._fb_tx = E2ESender(layouts["DriveFeedback"], self.feedback_id)
        self._sp_tx = E2ESender(layouts["Setpoint"], self.setpoint_id)
        self._cmd_tx = E2ESender(layouts["TorqueCommand"], self.command_id)
        m = self._maps["DriveFeedback"].indices
        self._fb_idx = m
        self._cmd_idx = self._maps["TorqueCommand"].indices
        self._sp_idx = self._maps["Setpoint"].indices
        self._cmd_template = [0.0] * self._maps["TorqueCommand"].width

    @classmethod
    def from_dbc(cls, dbc_text: str, node_id: int, max_counter_delta: int = 3) -> DrivectlProfile:
        return cls(compile_dbc(dbc_text), node_id, max_counter_delta)

    def rejected(self) -> Counter[str]:
        """Rejections so far, keyed ``Message.reason``."""
        out: Counter[str] = Counter()
        for name, rx in (
            ("DriveFeedback", self._fb_rx),
            ("Setpoint", self._sp_rx),
            ("TorqueCommand", self._cmd_rx),
        ):
            for reason, n in rx.rejected.items():
                out[f"{name}.{reason}"] += n
        return out

    def rejected_total(self, reason: Reason | None = None) -> int:
        if reason is None:
            return (
                self._fb_rx.total_rejected
                + self._sp_rx.total_rejected
                + self._cmd_rx.total_rejected
            )
        return sum(rx.rejected[reason] for rx in (self._fb_rx, self._sp_rx, self._cmd_rx))

    @property
    def feedback_lost(self) -> int:
        return self._fb_rx.lost

    def resync_feedback(self) -> None:
        self._fb_rx.resync()

    # -- controller side

    def decode_feedback(self, can_id: int, data: bytes | bytearray) -> DriveFeedback | None:
        v = self._fb_rx.open(can_id, data)
        if v is None:
            return None
        i = self._fb_idx
        return DriveFeedback(
            v[i[0]],
            v[i[1]] != 0,
            v[i[2]] != 0,
            v[i[3]] != 0,
            v[i[4]] != 0,
            int(v[i[5]]),
            int(v[i[6]]),
        )

    def encode_command(self, torque_nm: float, enable: bool) -> bytes:
        values = self._cmd_template.copy()
        values[self._cmd_idx[0]] = torque_nm
        values[self._cmd_idx[1]] = enable
        return self._cmd_tx.seal(values)

    def decode_setpoint(self, can_id: int, data: bytes | bytearray) -> Setpoint | None:
        v = self._sp_rx.open(can_id, data)
        if v is None:
            return None
        i = self._sp_idx
        return Setpoint(v[i[0]], v[i[1]] != 0, v[i[2]] != 0)

    def encode_status(self, status: ControllerStatus) -> bytes:
        m = self._maps["ControllerStatus"]
        layout = m.layout
        values = m.to_values(status)
        # informational: clamp estimates into what the frame can carry
        for i in m.indices[2:5]:
            s = layout.signals[i]
            values[i] = min(max(values[i], s.minimum), s.maximum)
        return layout.pack(values)

    def decode_status(self, data: bytes | bytearray) -> ControllerStatus:
        m = self._maps["ControllerStatus"]
        v = m.layout.unpack(data)
        if isinstance(v, str):
            raise FrameError(f"Expected a valid ControllerStatus, but got a {v} value.")
        i = m.indices
        return ControllerStatus(
            int(v[i[0]]),
            int(v[i[1]]),
            v[i[2]],
            v[i[3]],
            v[i[4]],
            v[i[5]] != 0,
            v[i[6]] != 0,
            v[i[7]] != 0,
            v[i[8]] != 0,
        )

    # -- drive side (the emulator)

    def encode_feedback(self, fb: DriveFeedback) -> bytes:
        return self._fb_tx.seal(self._maps["DriveFeedback"].to_values(fb))

    def decode_command(self, can_id: int, data: bytes | bytearray) -> TorqueCommand | None:
        v = self._cmd_rx.open(can_id, data)
        if v is None:
            return None
        i = self._cmd_idx
        return TorqueCommand(v[i[0]], v[i[1]] != 0)

    # -- host side

    def encode_setpoint(self, sp: Setpoint) -> bytes:
        return self._sp_tx.seal(self._maps["Setpoint"].to_values(sp))
