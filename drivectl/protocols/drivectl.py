"""drivectl's own drive protocol (``config/drivectl.dbc``): one feedback frame per sample.

DriveFeedback (drive -> controller) carries the velocity, the drive's enabled, fault and
watchdog bits and the timing it announces (input delay, latch mode); TorqueCommand
(controller -> drive) the torque and the enable bit, once per feedback frame.  Both are
sealed with an alive counter and a CRC (``drivectl.codec.e2e``): losses are the counter's
gaps.  Enabling is the command's enable bit: ``enable``, ``disable`` and ``clear_faults``
set it and send it at once with zero torque (``enable`` sends nothing when the drive
reports itself enabled already); every ``torque`` carries it.  A fault or a
tripped watchdog is acknowledged by a command with the bit off.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from drivectl.bus_budget import PeriodicFrame
from drivectl.codec import LATCH_MODES, DrivectlProfile
from drivectl.codec.layout import MessageLayout
from drivectl.config.schema import Node
from drivectl.fast import new_record
from drivectl.protocols.base import (
    NO_EVENTS,
    DriveState,
    DriveStatus,
    DriveTiming,
    Event,
    Feedback,
    Frame,
    OwnClock,
    Rejected,
    RemoteRequest,
)

_NOTHING_DUE: tuple[tuple[Frame, ...], tuple[Event, ...]] = ((), NO_EVENTS)
DRIVE_FAULT_CODE = 1
WATCHDOG_CODE = 2
_STATES = {
    (False, False, False): DriveState(DriveStatus.READY, 0, "ready"),
    (True, False, False): DriveState(DriveStatus.ENABLED, 0, "enabled"),
}


def drive_state(enabled: bool, fault: bool, watchdog: bool) -> DriveState:
    """The state a DriveFeedback frame's three bits say."""
    known = _STATES.get((enabled, fault, watchdog))
    if known is not None:
        return known
    if fault:
        return DriveState(DriveStatus.FAULTED, DRIVE_FAULT_CODE, "the drive reports a fault")
    return DriveState(DriveStatus.FAULTED, WATCHDOG_CODE, "the drive's command watchdog expired")


@dataclass(frozen=True, slots=True)
class DrivectlWire:
    """``wire:`` for ``profile: drivectl`` (the default profile)."""

    dbc: Path = Path("drivectl.dbc")
    node_id: int = 1
    max_counter_delta: int = 3
    profile: str = "drivectl"
    estop_on_fault: bool = False  # no emergency stop of its own: disable is the stop


WIRE_KEYS = ("profile", "dbc", "node_id", "max_counter_delta")


def parse_wire(node: Node | None, base_dir: Path) -> DrivectlWire:
    """``wire:`` (None: no such key), relative paths from ``base_dir``."""
    d = DrivectlWire()
    if node is None:
        return DrivectlWire(dbc=base_dir / d.dbc)
    node.keys(required=(), optional=WIRE_KEYS)
    dbc = base_dir / d.dbc
    if "dbc" in node:
        path = Path(node["dbc"].string())
        dbc = path if path.is_absolute() else base_dir / path
    return DrivectlWire(
        dbc=dbc,
        node_id=node["node_id"].integer(ge=1, le=127) if "node_id" in node else d.node_id,
        max_counter_delta=(
            node["max_counter_delta"].integer(ge=1, le=15)
            if "max_counter_delta" in node
            else d.max_counter_delta
        ),
    )


def make(
    layouts: dict[str, MessageLayout], wire: DrivectlWire, sample_time_s: float
) -> DrivectlProtocol:
    """The registry's entry: drivectl's protocol on ``wire``'s node."""
    codec = DrivectlProfile(layouts, wire.node_id, wire.max_counter_delta)
    return DrivectlProtocol(codec, sample_time_s)


class DrivectlProtocol(OwnClock):
    name = "drivectl"

    def __init__(self, codec: DrivectlProfile, sample_time_s: float = 0.02) -> None:
        self.codec = codec
        self._ts = sample_time_s
        self.node_id = codec.node_id
        self.feedback_id = codec.feedback_id
        self.command_id = codec.command_id
        self._rx = codec.feedback_stream
        self._decode = codec.decode_feedback
        self._encode = codec.encode_command
        self._enable = False
        self._enabled = False  # the last feedback's bits
        self._fault = False
        self._watchdog = False
        self._lost = 0
        self._announced = False

    @property
    def receive_ids(self) -> tuple[int, ...]:
        return (self.feedback_id,)

    @property
    def send_ids(self) -> tuple[int, ...]:
        return (self.command_id,)

    def on_frame(self, can_id: int, data: bytes, now_s: float) -> tuple[Event, ...]:
        if can_id != self.feedback_id:
            return NO_EVENTS
        fb = self._decode(can_id, data)
        if fb is None:
            return (Rejected("DriveFeedback", str(self._rx.last_reason), 1),)
        velocity, enabled, fault, watchdog, _, delay_samples, latch = fb
        lost = self._rx.lost
        gap = lost - self._lost
        self._lost = lost
        sample = new_record(Feedback, (velocity, now_s, gap))
        if (
            enabled is not self._enabled
            or fault is not self._fault
            or watchdog is not self._watchdog
            or not self._announced
        ):
            self._enabled = enabled
            self._fault = fault
            self._watchdog = watchdog
            state = drive_state(enabled, fault, watchdog)
            if not self._announced:
                self._announced = True
                return (DriveTiming(delay_samples, LATCH_MODES[latch]), state, sample)
            return (state, sample)
        return (sample,)

    def command_torque(self, can_id: int, data: bytes) -> float | None:
        codec = self.codec
        if can_id != codec.command_id:
            return None
        command = codec.read_command(data)
        return None if command is None else command.torque_nm

    def torque(self, torque_nm: float) -> Frame:
        return self.command_id, self._encode(torque_nm, self._enable)

    def _command(self, enable: bool) -> tuple[Frame, ...]:
        self._enable = enable
        return ((self.command_id, self._encode(0.0, enable)),)

    def enable(self, now_s: float) -> tuple[Frame, ...]:
        if self._enabled:  # the drive says it is: the next torque frame carries the bit
            self._enable = True
            return ()
        return self._command(True)

    def disable(self, now_s: float) -> tuple[Frame, ...]:
        return self._command(False)

    def clear_faults(self, now_s: float) -> tuple[Frame, ...]:
        return self._command(False)

    def estop(self, now_s: float) -> tuple[Frame, ...]:
        return self._command(False)  # no emergency stop of its own: torque off at once

    def poll(self, now_s: float) -> tuple[tuple[Frame, ...], tuple[Event, ...]]:
        return _NOTHING_DUE  # no heartbeat: a silent drive is the feedback timeout

    def requests(self, now_s: float) -> tuple[RemoteRequest, ...]:
        return ()  # the feedback frame carries all there is

    def periodic(self) -> tuple[PeriodicFrame, ...]:
        rate = 1.0 / self._ts
        return (
            PeriodicFrame(f"node {self.node_id}: DriveFeedback", 8, rate),
            PeriodicFrame(f"node {self.node_id}: TorqueCommand", 8, rate),
        )

    def rejected(self) -> Counter[str]:
        out: Counter[str] = Counter()
        for reason, n in self._rx.rejected.items():
            out[f"DriveFeedback.{reason}"] += n
        return out
