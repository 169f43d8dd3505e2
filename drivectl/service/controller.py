"""The daemon's per-sample path, shared by ``drivectl run`` and ``drivectl sim``.

Frames in, a ``Handled`` out (the frames to send, the sample a feedback event made, the
notes worth a log line); the time comes in as an argument; no I/O.  The controller knows
no protocol: the drive's ``DriveProtocol`` turns frames into events (a feedback sample,
the drive's state, a rejection) and intents (enable, torque, disable) into frames; the
host's Setpoint and ControllerStatus messages go through ``HostLink``.  Per feedback
sample: one step of the core loop -> the safety supervisor's choice of command -> the
protocol's torque frame.  The estimator's update for sample k completes when y[k+1]
arrives (``AdaptiveLoop.step``).

No torque is sent before the drive reports itself enabled: until then (supervisor state
INIT) the controller asks the protocol to enable the drive (``enable: on_start`` at once,
``on_setpoint`` when a Setpoint frame asks) or to clear its fault.  The supervisor
(``Safety``) chooses each sample's command: the adaptive law, the PI fallback, the stop
ramp, or zero torque; a transition to SAFE_STOP or FAULT sends the protocol's disable
frames at once.

An ``Experiment`` (identify's excitation, ``core.excitation``) chooses the command instead
of the adaptive law and the PI while the supervisor lets the axis run (ADAPTIVE, FALLBACK),
and hears what went out; every stop path stays the supervisor's; when it is ``finished``
the axis stops as on a stop request (the ramp).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple, Protocol

from drivectl.build import make_loop
from drivectl.codec import ControllerStatus
from drivectl.config import DriveConfig
from drivectl.core.estimators import Estimator
from drivectl.core.loop import StepResult
from drivectl.core.monitors import FramePeriod
from drivectl.core.supervisor import State, Trigger
from drivectl.fast import ENABLED, FALLBACK, FAULTED, INIT, new_record
from drivectl.protocols.base import (
    DriveProtocol,
    DriveState,
    DriveTiming,
    Event,
    Feedback,
    Frame,
    Note,
    Reading,
    Rejected,
    RemoteRequest,
    Severity,
)
from drivectl.service.host import HostLink
from drivectl.service.reference_source import ReferenceSource
from drivectl.service.safety import TORQUE_OFF_STATES, Safety, Transitioned

STOPPED_STATES = TORQUE_OFF_STATES
# an axis stops when it leaves the states it may start or run in (for the stop ramp,
# SAFE_STOP or FAULT), or when a stopped one faults; not when its ramp ends
_S = State
STOP_TRANSITIONS = frozenset(
    {
        (_S.INIT, _S.SAFE_STOP),
        (_S.INIT, _S.FAULT),
        (_S.ADAPTIVE, _S.STOPPING),
        (_S.ADAPTIVE, _S.SAFE_STOP),
        (_S.ADAPTIVE, _S.FAULT),
        (_S.FALLBACK, _S.STOPPING),
        (_S.FALLBACK, _S.SAFE_STOP),
        (_S.FALLBACK, _S.FAULT),
        (_S.STOPPING, _S.FAULT),
        (_S.SAFE_STOP, _S.FAULT),
    }
)
PERIOD_TOLERANCE = 0.1  # the frames' measured period against sample_time
MOVING_STATES = (State.ADAPTIVE, State.FALLBACK, State.STOPPING)


class Sample(NamedTuple):
    """One processed feedback sample (a telemetry row)."""

    k: int
    time_s: float  # k * sample_time since the loop started
    reference: float
    velocity_measured: float
    result: StepResult  # the adaptive law's step (its command is the law's candidate)
    command: float  # what was sent: the supervisor's choice
    state: int
    fault_code: int
    monitors: int  # safety.Flag bits
    excitation: float  # smallest eigenvalue of the windowed information matrix


class Experiment(Protocol):
    """A run that chooses the command while the axis runs and records what was sent."""

    @property
    def finished(self) -> bool: ...

    def command(self, k: int, y: float) -> float: ...

    def sent(self, k: int, y: float, u: float, state: State, lost: int) -> None: ...

    def announced(self, input_delay_samples: int) -> None:
        """The drive announced its input delay (its first feedback frame)."""
        ...


class Handled(NamedTuple):
    """What one call did: the frames to send now (in order), the sample it made (a feedback
    event the loop stepped on) or None, what is worth a log line, and the transition by
    which the axis stopped of its own accord in this call (``STOP_TRANSITIONS``), if any:
    what its safety group hears (``drivectl.service.axes``)."""

    frames: list[Frame]
    sample: Sample | None
    notes: list[Note]
    stopped: Transitioned | None = None


_NO_NOTES: list[Note] = []  # shared, never appended to


class Controller:
    __slots__ = (
        "_ahead",
        "_estop_on_fault",
        "_experiment",
        "_notes",
        "_on_setpoint",
        "_period",
        "_period_off",
        "_read",
        "_status_countdown",
        "_status_every",
        "_stopped",
        "_torque",
        "drive",
        "host",
        "k",
        "loop",
        "protocol",
        "readings",
        "reference",
        "safety",
        "ts",
    )

    def __init__(
        self,
        drive: DriveConfig,
        protocol: DriveProtocol,
        host: HostLink,
        reference: ReferenceSource,
        estimator: Estimator | None = None,
        experiment: Experiment | None = None,
    ) -> None:
        """``estimator``: instead of the one ``drive.estimator`` describes (a tool's seam:
        tools/compare_estimators.py runs the oracle through the same path); ``experiment``:
        the command's source while the axis runs (``drivectl identify``)."""
        self.drive = drive
        self.protocol = protocol
        # the per-sample pair, bound once (a call through the Protocol type looks the
        # method up by name every time)
        self._read: Callable[[int, bytes, float], tuple[Event, ...]] = protocol.on_frame
        self._torque: Callable[[float], Frame] = protocol.torque
        self.host = host
        self.reference = reference
        self.loop = make_loop(drive, estimator)
        self.safety = Safety(drive, self.loop)
        self.ts = drive.sample_time_s
        self._ahead = drive.control.input_delay_samples
        self.k = 0
        self._notes: list[Note] = []
        self.readings: dict[str, float] = {}  # the drive's latest telemetry values, by name
        self._estop_on_fault = drive.service.wire.estop_on_fault
        self._period = FramePeriod()
        self._period_off = False
        self._on_setpoint = drive.service.enable == "on_setpoint"
        self._status_every = max(1, round(1.0 / (drive.service.status_rate_hz * self.ts)))
        self._status_countdown = 0
        self._stopped: Transitioned | None = None
        self._experiment = experiment

    @property
    def running(self) -> bool:
        """Moving under control: ADAPTIVE, FALLBACK or the stop ramp."""
        return self.safety.supervisor.state in MOVING_STATES

    @property
    def receive_ids(self) -> tuple[int, ...]:
        return self.protocol.receive_ids + self.host.receive_ids

    # -- frames in

    def on_frame(self, can_id: int, data: bytes, now_s: float) -> Handled:
        events = self._read(can_id, data, now_s)
        out: list[Frame] = []
        sample: Sample | None = None
        if len(events) == 1 and isinstance(events[0], Feedback):  # the usual frame
            sample = self._on_sample(events[0], out)
        elif events:
            for event in events:
                if isinstance(event, Feedback):
                    sample = self._on_sample(event, out)
                else:
                    self._on_event(event, now_s)
        else:
            host = self.host.on_frame(can_id, data)
            if host is None:
                return new_record(Handled, (out, None, _NO_NOTES, None))
            if isinstance(host, Rejected):
                self.safety.on_invalid(now_s, host.frames)
            else:
                self.reference.on_setpoint(host, now_s)
                if host.fault_reset:
                    self.safety.request_reset(now_s)
        return self._finish(out, sample, now_s)

    def _on_event(self, event: Event, now_s: float) -> None:
        if isinstance(event, Reading):
            self.readings[event.name] = event.value
        elif isinstance(event, DriveState):
            self._notes.append(_drive_note(self.protocol, event))
            self.safety.on_drive_state(event)
        elif isinstance(event, Rejected):
            self.safety.on_invalid(now_s, event.frames)
        elif isinstance(event, DriveTiming):
            self._announce(event)
        elif isinstance(event, Note):
            self._notes.append(event)

    def _on_sample(self, fb: Feedback, out: list[Frame]) -> Sample | None:
        safety = self.safety
        protocol = self.protocol
        y = fb.velocity_rad_s
        now_s = fb.time_s
        safety.on_sample(y, now_s)
        period = self._period.add(now_s)
        if period is not None:
            self._check_period(period)
        want = self.reference.enable_request if self._on_setpoint else True
        experiment = self._experiment
        if experiment is not None and experiment.finished:
            want = False
        supervisor = safety.supervisor
        state = supervisor.state
        if state is INIT:
            status = safety.drive_state.status
            if not want:
                out.extend(protocol.disable(now_s))
                return None
            if status is FAULTED:
                out.extend(protocol.clear_faults(now_s))
                return None
            bring_up = protocol.enable(now_s)
            if status is not ENABLED:
                # the bring-up's next step, or (waiting for the drive) zero torque: the
                # drive's command watchdog is fed every sample
                out.extend(bring_up or (protocol.torque(0.0),))
                return None
            safety.start()
            self.k = 0
            self.loop.reset()
            self._notes.append(Note(Severity.INFO, "drive enabled: adaptive loop running"))
        elif not want and (state is State.ADAPTIVE or state is FALLBACK):
            safety.request_stop(y)
        if fb.lost:
            self.loop.gap()
        k = self.k
        r, r_ahead = self.reference.at(k, now_s)
        stopped = supervisor.state in STOPPED_STATES
        res = self.loop.step(y, r, r_ahead)
        if stopped:
            self.loop.override(0.0)
            u = 0.0
        elif experiment is None:
            u = safety.shape_command(res, r, y)
        else:
            u = safety.shape_command(res, r, y, experiment.command(k, y))
        state = supervisor.state
        if experiment is not None:
            experiment.sent(k, y, u, state, fb.lost)
        if not (safety.reports and self._torque_off(out, now_s)):
            out.append(self._torque(u))
        sample = new_record(
            Sample,
            (
                k,
                k * self.ts,
                r,
                y,
                res,
                u,
                state,
                safety.fault_code,
                safety.flags,
                safety.min_eigenvalue,
            ),
        )
        self.k = k + 1
        countdown = self._status_countdown - 1
        if countdown <= 0:
            countdown = self._status_every
            out.append(self.host.status(self.status(res)))
        self._status_countdown = countdown
        return sample

    def _torque_off(self, out: list[Frame], now_s: float) -> bool:
        """Carry out the bus side of the transitions reported so far (their notes queued):
        TORQUE_OFF into SAFE_STOP or FAULT sends the protocol's disable frames now (its
        emergency stop into FAULT with ``wire.estop_on_fault``).  True if it sent any."""
        sent = False
        for report in self.safety.reports:
            if isinstance(report, Transitioned):
                self._notes.append(self._transition_note(report))
                if (
                    report.trigger is not Trigger.GROUP_STOP
                    and (report.before, report.after) in STOP_TRANSITIONS
                ):
                    self._stopped = report
                if report.after in STOPPED_STATES and report.before not in STOPPED_STATES:
                    estop = self._estop_on_fault and report.after is State.FAULT
                    out.extend(
                        self.protocol.estop(now_s) if estop else self.protocol.disable(now_s)
                    )
                    sent = True
                elif report.after is State.FAULT and self._estop_on_fault:
                    out.extend(self.protocol.estop(now_s))  # SAFE_STOP, then FAULT
                    sent = True
            else:
                self._notes.append(report)
        self.safety.reports.clear()
        return sent

    def _finish(self, out: list[Frame], sample: Sample | None, now_s: float) -> Handled:
        if self.safety.reports:
            self._torque_off(out, now_s)
        notes = self._notes
        if notes:
            self._notes = []
        else:
            notes = _NO_NOTES
        stopped = self._stopped
        self._stopped = None
        return new_record(Handled, (out, sample, notes, stopped))

    def _transition_note(self, t: Transitioned) -> Note:
        text = (
            f"supervisor: {t.before.name} -> {t.after.name} on {t.trigger.value} "
            f"(fault code {t.code.name}): {t.action.value}"
        )
        if t.trigger is Trigger.DRIVE_FAULT:
            text += f" (drive: {self.safety.drive_state.text})"
        severity = Severity.WARNING if t.after in STOPPED_STATES else Severity.INFO
        return Note(severity, text)

    # -- no frame needed

    def tick(self, now_s: float) -> Handled:
        """Called on every loop iteration: the protocol's own clock (heartbeats, bring-up
        timeouts) and the feedback timeout, which sends the disable frames at once."""
        frames, events = self.protocol.poll(now_s)
        for event in events:
            self._on_event(event, now_s)
        self.safety.tick(now_s)
        if not frames and not self.safety.reports and not self._notes:
            return _IDLE
        return self._finish(list(frames), None, now_s)

    def requests(self, now_s: float) -> tuple[RemoteRequest, ...]:
        """The protocol's RTR requests due now (low-rate reads for telemetry: ``readings``)."""
        return self.protocol.requests(now_s)

    def cycle(self, now_s: float) -> tuple[Frame, ...]:
        """The frames that start a sample on the controller's clock (CANopen's SYNC)."""
        return self.protocol.cycle(now_s)

    def on_bus_state(self, ok: bool, now_s: float) -> Handled:
        self.safety.on_bus(ok)
        return self._finish([], None, now_s)

    def group_stop(self, now_s: float) -> Handled:
        """Another axis of the safety group stopped: this one stops by its own stop mode (its
        disable frames at once for a torque-off stop; the ramp from its next sample)."""
        self.safety.group_stop()
        return self._finish([], None, now_s)

    def reset(self, now_s: float) -> Handled:
        """A fault-reset request (Setpoint bit or ``drivectl reset``)."""
        self.safety.request_reset(now_s)
        return self._finish([], None, now_s)

    def _check_period(self, period_s: float) -> None:
        """Said once when the frames come at another rate than ``sample_time`` (by more than
        10 % over a second), and once when they agree again."""
        off = abs(period_s / self.ts - 1.0) > PERIOD_TOLERANCE
        if off is self._period_off:
            return
        self._period_off = off
        if off:
            self._notes.append(
                Note(
                    Severity.WARNING,
                    f"feedback frames come every {period_s * 1e3:.3g} ms over the last second, "
                    f"but sample_time is {self.ts * 1e3:g} ms ({self.drive.source}): set the "
                    "drive's message rate or sample_time so that they agree",
                )
            )
        else:
            self._notes.append(
                Note(Severity.INFO, f"feedback frames every {period_s * 1e3:.3g} ms again")
            )

    def _announce(self, timing: DriveTiming) -> None:
        n = self.drive.control.input_delay_samples
        mode = timing.latch
        self._notes.append(
            Note(
                Severity.INFO,
                f"first feedback: drive announces latch {mode}, "
                f"input delay {timing.input_delay_samples}",
            )
        )
        if mode != "unknown" and self._experiment is not None:
            self._experiment.announced(timing.input_delay_samples)
        if mode != "unknown" and timing.input_delay_samples != n:
            hold = self.drive.service.safety.delay_mismatch == "fallback"
            self._notes.append(
                Note(
                    Severity.ERROR if hold else Severity.WARNING,
                    f"control.input_delay_samples is {n} but the drive announces "
                    f"{timing.input_delay_samples} ({self.drive.source})"
                    + (": FALLBACK, no adaptation until the config is put right" if hold else ""),
                )
            )
            if hold:
                self.safety.block_adaptation()

    # -- frames out on their own

    def status(self, res: StepResult | None = None) -> ControllerStatus:
        est = self.loop.estimator
        state = self.safety.supervisor.state
        return new_record(  # ControllerStatus, without its Python-level __new__
            ControllerStatus,
            (
                int(state),
                int(self.safety.fault_code),
                est.a,
                est.b,
                est.d,
                bool(res is not None and res.adapted),
                est.frozen,
                bool(res is not None and res.saturated),
                state is FALLBACK,
            ),
        )

    def stop_frames(self, now_s: float) -> tuple[Frame, ...]:
        """Zero torque, the drive disabled: what goes out on shutdown."""
        return self.protocol.disable(now_s)


_IDLE = Handled([], None, [], None)  # shared, never appended to: nothing happened


def _drive_note(protocol: DriveProtocol, state: DriveState) -> Note:
    code = f" (code 0x{state.code:X})" if state.code else ""
    severity = Severity.WARNING if state.status is FAULTED else Severity.INFO
    return Note(severity, f"drive {protocol.name} node {protocol.node_id}: {state.text}{code}")
