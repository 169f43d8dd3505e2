"""drivectl's own wire profile: typed messages <-> frames, compiled once from the DBC.

CAN id = base id + node id (node 1..127, as CANopen's 0x180 + node does).
The DBC carries node 1's ids; the bases are those ids minus 1.  Each endpoint
(controller, drive emulator, host) makes its own ``DrivectlProfile`` so its
counters are its own.  The profile is pure: text in, values and bytes out.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from typing import NamedTuple, TypeVar

from drivectl.codec.e2e import E2EReceiver, E2ESender, Reason
from drivectl.codec.layout import MessageLayout, compile_database
from drivectl.errors import FrameError

DBC_NODE = 1
ESTIMATES = ("a_hat", "b_hat", "d_hat")  # ControllerStatus fields clamped into their signals
T = TypeVar("T")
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


def compile_dbc(dbc_text: str) -> dict[str, MessageLayout]:
    """A DBC with drivectl's four messages, compiled (FrameError naming what is wrong)."""
    layouts = compile_database(dbc_text)
    check_messages(layouts)
    return layouts


def check_messages(layouts: dict[str, MessageLayout]) -> None:
    for name in FIELDS:
        if name not in layouts:
            raise FrameError(f'Expected message "{name}" in the DBC, but it is missing.')


class DrivectlProfile:
    """Encode and decode the four messages of one node; counts rejections by reason.

    ``decode_feedback(can_id, data)`` and ``encode_command(torque_nm, enable)`` (the
    controller's per-sample pair) and ``decode_command(can_id, data)`` (the drive's)
    are attributes bound in ``__init__`` straight to the stream's receiver or sender.
    """

    name = "drivectl"

    def __init__(
        self, layouts: dict[str, MessageLayout], node_id: int, max_counter_delta: int = 3
    ) -> None:
        if not 1 <= node_id <= 127:
            raise ValueError(f"node id must be in 1..127, got {node_id!r}")
        check_messages(layouts)
        self.node_id = node_id
        self.ids = {name: layouts[name].frame_id - DBC_NODE + node_id for name in FIELDS}
        self.feedback_id = self.ids["DriveFeedback"]
        self.command_id = self.ids["TorqueCommand"]
        self.status_id = self.ids["ControllerStatus"]
        self.setpoint_id = self.ids["Setpoint"]

        def signals(name: str) -> list[str]:
            return list(FIELDS[name].values())

        def rx(name: str, make: type[T]) -> E2EReceiver[T]:
            read = layouts[name].reader(signals(name), make)
            return E2EReceiver(layouts[name], self.ids[name], max_counter_delta, read)

        def tx(name: str) -> E2ESender:
            return E2ESender(layouts[name], self.ids[name], signals(name))

        self._fb_rx = rx("DriveFeedback", DriveFeedback)
        self._sp_rx = rx("Setpoint", Setpoint)
        self._cmd_rx = rx("TorqueCommand", TorqueCommand)
        self._fb_tx = tx("DriveFeedback")
        self._sp_tx = tx("Setpoint")
        self._cmd_tx = tx("TorqueCommand")
        # the per-sample path: bound straight to the receivers and senders
        self.decode_feedback: Callable[[int, bytes | bytearray], DriveFeedback | None]
        self.decode_feedback = self._fb_rx.open
        self.encode_command: Callable[[float, bool], bytes] = self._cmd_tx.send
        self.decode_command: Callable[[int, bytes | bytearray], TorqueCommand | None]
        self.decode_command = self._cmd_rx.open
        # the drive's: encode_feedback_values(*the fields of DriveFeedback)
        self.encode_feedback_values: Callable[..., bytes] = self._fb_tx.send
        status = layouts["ControllerStatus"]
        self._status_write = status.writer(signals("ControllerStatus"))
        self._status_length = status.length
        estimates = (status.signals[status.index(FIELDS["ControllerStatus"][f])] for f in ESTIMATES)
        self._estimate_ranges = tuple((s.minimum, s.maximum) for s in estimates)
        self._status_read = layouts["ControllerStatus"].reader(
            signals("ControllerStatus"), ControllerStatus
        )
        self._command_read = layouts["TorqueCommand"].reader(
            signals("TorqueCommand"), TorqueCommand
        )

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
        """DriveFeedback frames lost so far (counter deltas above 1 that were accepted)."""
        return self._fb_rx.lost

    @property
    def feedback_stream(self) -> E2EReceiver[DriveFeedback]:
        """The DriveFeedback receiver (its ``lost`` count, read per sample)."""
        return self._fb_rx

    @property
    def setpoint_stream(self) -> E2EReceiver[Setpoint]:
        return self._sp_rx

    def resync_feedback(self) -> None:
        self._fb_rx.resync()

    # -- controller side

    def decode_setpoint(self, can_id: int, data: bytes | bytearray) -> Setpoint | None:
        return self._sp_rx.open(can_id, data)

    def encode_status(self, status: ControllerStatus) -> bytes:
        state, code, a, b, d, adapting, frozen, saturated, fallback = status
        # informational: the estimates clamped into what the frame can carry
        (a_lo, a_hi), (b_lo, b_hi), (d_lo, d_hi) = self._estimate_ranges
        raw = self._status_write(
            state,
            code,
            min(max(a, a_lo), a_hi),
            min(max(b, b_lo), b_hi),
            min(max(d, d_lo), d_hi),
            adapting,
            frozen,
            saturated,
            fallback,
        )
        return raw.to_bytes(self._status_length, "little")

    def read_command(self, data: bytes | bytearray) -> TorqueCommand | None:
        """A TorqueCommand read back without its stream's counter and CRC checks (a
        recorded log's frames, in any order)."""
        v = self._command_read(int.from_bytes(data, "little"))
        return None if isinstance(v, str) else v

    def decode_status(self, data: bytes | bytearray) -> ControllerStatus:
        v = self._status_read(int.from_bytes(data, "little"))
        if isinstance(v, str):
            raise FrameError(f"Expected a valid ControllerStatus, but got a {v} value.")
        return v

    # -- drive side (the emulator)

    def encode_feedback(self, fb: DriveFeedback) -> bytes:
        return self._fb_tx.send(*fb)

    # -- host side

    def encode_setpoint(self, sp: Setpoint) -> bytes:
        return self._sp_tx.send(*sp)
