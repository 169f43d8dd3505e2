"""What ``drivectl monitor`` shows, from the frames it overhears (pure: frames and times in,
a typed snapshot out; no bus, no clock).

It decodes each axis's frames with a listen-only instance of the axis's own protocol (the
drive's frames: velocity, the drive's state, rejections by reason) and host link (the
daemon's ControllerStatus: the supervisor's state and fault code, the estimates and
flags; a host's Setpoints: the reference), and reads the daemon's commands back
(``command_torque``).  It never makes a frame.
"""

from __future__ import annotations

from collections import Counter, deque
from typing import NamedTuple

from drivectl.build import frame_times, make_links
from drivectl.config import MachineConfig
from drivectl.core.supervisor import State
from drivectl.protocols.base import DriveProtocol, DriveState, Feedback, Rejected
from drivectl.service.host import HostLink
from drivectl.service.safety import FaultCode

HISTORY = 240  # samples of speed and reference kept for the plot
RATE_WINDOW_S = 1.0
ROLES = ("drive", "command", "status", "setpoint")


class AxisSnapshot(NamedTuple):
    name: str
    protocol: str  # "odrive node 3"
    state: str  # the supervisor's, from ControllerStatus ("-" before the first)
    fault: str
    drive: str  # the drive's own state, as its protocol reads it
    speed_rad_s: float | None
    reference_rad_s: float | None  # from Setpoint frames (a profile reference is not on the bus)
    torque_nm: float | None
    estimates: tuple[float, float, float] | None
    flags: str  # adapting, frozen, saturated, fallback
    rates_hz: dict[str, float]  # frames per second by role, over the last second
    rejected: dict[str, int]  # "message.reason" -> frames
    speeds: tuple[float, ...]
    transitions: tuple[str, ...]  # the supervisor's changes seen (s since the first frame)


class BusSnapshot(NamedTuple):
    frames: int
    load: float  # share of the bus over the last second (worst-case stuffing)
    unknown: int  # frames on ids no axis uses


class Snapshot(NamedTuple):
    axes: tuple[AxisSnapshot, ...]
    bus: BusSnapshot


class _Axis:
    """One axis's view: what its frames said last (owned by ``Watch``)."""

    def __init__(self, name: str, protocol: DriveProtocol, host: HostLink) -> None:
        self.name = name
        self.protocol = protocol
        self.host = host
        self.state = "-"
        self.fault = "-"
        self.drive = "-"
        self.speed: float | None = None
        self.reference: float | None = None
        self.torque: float | None = None
        self.estimates: tuple[float, float, float] | None = None
        self.flags = ""
        self.speeds: deque[float] = deque(maxlen=HISTORY)
        self.times: dict[str, deque[float]] = {role: deque() for role in ROLES}
        self.transitions: deque[str] = deque(maxlen=8)
        self.host_rejected: Counter[str] = Counter()


class Watch:
    """Every axis of ``machine``, fed with each frame seen and its time."""

    def __init__(self, machine: MachineConfig) -> None:
        self.axes: list[_Axis] = []
        self.route: dict[int, tuple[_Axis, str]] = {}
        for drive, (protocol, host) in zip(machine.axes, make_links(machine), strict=True):
            axis = _Axis(drive.name, protocol, host)
            self.axes.append(axis)
            for can_id in protocol.receive_ids:
                self.route[can_id] = (axis, "drive")
            for can_id in protocol.send_ids:
                self.route.setdefault(can_id, (axis, "command"))
            self.route[host.status_id] = (axis, "status")
            self.route[host.setpoint_id] = (axis, "setpoint")
        self._cost = frame_times(machine)
        self._bus: deque[tuple[float, float]] = deque()  # (time, bus time of the frame)
        self.frames = 0
        self.unknown = 0
        self.first_s: float | None = None  # the first frame's time: the screen's time 0

    @property
    def ids(self) -> tuple[int, ...]:
        return tuple(self.route)

    def on_frame(self, can_id: int, data: bytes, t: float) -> None:
        self.frames += 1
        if self.first_s is None:
            self.first_s = t
        self._bus.append((t, self._cost[min(len(data), len(self._cost) - 1)]))
        routed = self.route.get(can_id)
        if routed is None:
            self.unknown += 1
            return
        axis, role = routed
        axis.times[role].append(t)
        if role == "drive":
            self._drive(axis, can_id, data, t)
        elif role == "command":
            torque = axis.protocol.command_torque(can_id, data)
            if torque is not None:
                axis.torque = torque
        elif role == "status":
            self._status(axis, data, t)
        else:
            setpoint = axis.host.on_frame(can_id, data)
            if isinstance(setpoint, Rejected):
                axis.host_rejected[f"{setpoint.message}.{setpoint.reason}"] += 1
            elif setpoint is not None:
                axis.reference = setpoint.velocity_rad_s

    def _drive(self, axis: _Axis, can_id: int, data: bytes, t: float) -> None:
        for event in axis.protocol.on_frame(can_id, data, t):
            if isinstance(event, Feedback):
                axis.speed = event.velocity_rad_s
                axis.speeds.append(event.velocity_rad_s)
            elif isinstance(event, DriveState):
                axis.drive = f"{event.status.value}: {event.text}"

    def _status(self, axis: _Axis, data: bytes, t: float) -> None:
        status = axis.host.read_status(data)
        if status is None:
            axis.host_rejected["ControllerStatus.invalid"] += 1
            return
        state = State(status.state).name if status.state in State._value2member_map_ else "?"
        fault = (
            FaultCode(status.fault_code).name
            if status.fault_code in FaultCode._value2member_map_
            else str(status.fault_code)
        )
        if (state, fault) != (axis.state, axis.fault):
            since = t - (self.first_s if self.first_s is not None else t)
            axis.transitions.append(f"{since:.3f} s {state} ({fault})")
        axis.state, axis.fault = state, fault
        axis.estimates = (status.a_hat, status.b_hat, status.d_hat)
        axis.flags = ", ".join(
            name
            for name, on in (
                ("adapting", status.adapting),
                ("frozen", status.frozen),
                ("saturated", status.saturated),
                ("fallback", status.fallback),
            )
            if on
        )

    def snapshot(self, now: float) -> Snapshot:
        """What to show at ``now`` (the frames' clock)."""
        since = now - RATE_WINDOW_S
        bus = self._bus
        while bus and bus[0][0] < since:
            bus.popleft()
        axes = []
        for a in self.axes:
            rates = {}
            for role, times in a.times.items():
                while times and times[0] < since:
                    times.popleft()
                rates[role] = len(times) / RATE_WINDOW_S
            rejected = dict(a.protocol.rejected() + a.host.rejected() + a.host_rejected)
            axes.append(
                AxisSnapshot(
                    a.name,
                    f"{a.protocol.name} node {a.protocol.node_id}",
                    a.state,
                    a.fault,
                    a.drive,
                    a.speed,
                    a.reference,
                    a.torque,
                    a.estimates,
                    a.flags,
                    rates,
                    rejected,
                    tuple(a.speeds),
                    tuple(a.transitions),
                )
            )
        load = sum(cost for _, cost in bus) / RATE_WINDOW_S
        return Snapshot(tuple(axes), BusSnapshot(self.frames, load, self.unknown))
