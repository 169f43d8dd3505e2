"""The daemon's per-sample path, shared by ``drivectl run`` and ``drivectl sim``.

Frames in, frames out (with the sample a feedback frame made: ``Handled``); the time comes
in as an argument; no I/O.  Per valid
DriveFeedback frame: validate (the codec) -> one step of the core loop -> the
safety supervisor's choice of command -> encode the TorqueCommand.  The
estimator's update for sample k completes when y[k+1] arrives
(``AdaptiveLoop.step``).

No torque is sent before valid feedback has arrived and the drive reports
itself enabled: until then (supervisor state INIT) the controller answers with
zero torque and the enable bit it wants (``enable: on_start`` at once,
``on_setpoint`` when a Setpoint frame asks).  The supervisor (``Safety``)
chooses each sample's command: the adaptive law, the PI fallback, the stop
ramp, or zero torque with enable off.
"""

from __future__ import annotations

from typing import NamedTuple

from drivectl.build import make_loop
from drivectl.codec import LATCH_MODES, ControllerStatus, DrivectlProfile, DriveFeedback
from drivectl.config import DriveConfig
from drivectl.core.estimators import Estimator
from drivectl.core.loop import StepResult
from drivectl.core.supervisor import State
from drivectl.service.reference_source import ReferenceSource
from drivectl.service.safety import Safety

Outgoing = list[tuple[int, bytes]]
STOPPED_STATES = (State.SAFE_STOP, State.FAULT)
# enum members as module constants: a class attribute lookup costs ~0.2 us per sample here
_INIT = State.INIT
_FALLBACK = State.FALLBACK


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


class Handled(NamedTuple):
    """What one frame did: the frames to send now, and the sample it made (a feedback frame
    the loop stepped on) or None."""

    frames: Outgoing
    sample: Sample | None


_new_sample = tuple.__new__  # a NamedTuple without its Python-level __new__ (per sample)


class Controller:
    __slots__ = (
        "_ahead",
        "_feedback_stream",
        "_lost_seen",
        "_on_setpoint",
        "_rejected_seen",
        "_status_countdown",
        "_status_every",
        "drive",
        "events",
        "feedback",
        "k",
        "loop",
        "profile",
        "reference",
        "running",
        "safety",
        "ts",
    )

    def __init__(
        self,
        drive: DriveConfig,
        profile: DrivectlProfile,
        reference: ReferenceSource,
        estimator: Estimator | None = None,
    ) -> None:
        """``estimator``: instead of the one ``drive.estimator`` describes (a tool's seam:
        tools/compare_estimators.py runs the oracle through the same path)."""
        self.drive = drive
        self.profile = profile
        self.reference = reference
        self.loop = make_loop(drive, estimator)
        self.safety = Safety(drive, self.loop)
        self.ts = drive.sample_time_s
        self._ahead = drive.control.input_delay_samples
        self.k = 0
        self.running = False
        self.events: list[str] = []  # things worth one log line, drained by the shell
        self.feedback: DriveFeedback | None = None
        self._lost_seen = 0
        self._feedback_stream = profile.feedback_stream
        self._rejected_seen = 0
        self._on_setpoint = drive.service.enable == "on_setpoint"
        self._status_every = max(1, round(1.0 / (drive.service.status_rate_hz * self.ts)))
        self._status_countdown = 0

    # -- frames in

    def on_frame(self, can_id: int, data: bytes, now_s: float) -> Handled:
        profile = self.profile
        if can_id == profile.feedback_id:
            return self._on_feedback(data, now_s)
        if can_id == profile.setpoint_id:
            sp = profile.decode_setpoint(can_id, data)
            if sp is not None:
                self.reference.on_setpoint(sp, now_s)
                if sp.fault_reset:
                    self.reset(now_s)
            return _new_sample(Handled, (self._count_rejections(now_s), None))
        return _new_sample(Handled, ([], None))

    def _count_rejections(self, now_s: float) -> Outgoing:
        rejected = self.profile.rejected_total()
        if rejected == self._rejected_seen:
            return []
        self.safety.on_invalid(now_s, rejected - self._rejected_seen)
        self._rejected_seen = rejected
        if self.safety.state in STOPPED_STATES and self.running:
            self.running = False
            return self._drain([self.stop_frame()])
        return self._drain([])

    def _on_feedback(self, data: bytes, now_s: float) -> Handled:
        profile = self.profile
        safety = self.safety
        fb = profile.decode_feedback(profile.feedback_id, data)
        if fb is None:  # rejected (and counted by reason)
            return _new_sample(Handled, (self._count_rejections(now_s), None))
        if self.feedback is None:
            self._announce(fb)
        self.feedback = fb
        safety.on_feedback(fb, now_s)
        want = self.reference.enable_request if self._on_setpoint else True
        supervisor = safety.supervisor
        state = supervisor.state
        if state is _INIT:
            if not want or not fb.enabled or fb.drive_fault or fb.watchdog_tripped:
                # ask the drive to enable, or acknowledge its fault or watchdog with enable off
                ack = fb.drive_fault or fb.watchdog_tripped
                command = profile.encode_command(0.0, want and not ack)
                return _new_sample(Handled, (self._drain([(profile.command_id, command)]), None))
            safety.start()
            self.k = 0
            self.loop.reset()
            self.events.append("drive enabled: adaptive loop running")
        elif not want and state in (State.ADAPTIVE, State.FALLBACK):
            safety.request_stop()
        lost = self._feedback_stream.lost
        if lost != self._lost_seen:
            self._lost_seen = lost
            self.loop.gap()
        k = self.k
        r, r_ahead = self.reference.at(k, now_s)
        y = fb.velocity_rad_s
        stopped = supervisor.state in STOPPED_STATES
        if stopped:  # torque off: learn nothing from coasting data that may be what tripped it
            self.loop.estimator.frozen = True
        res = self.loop.step(y, r, r_ahead)
        if stopped:
            self.loop.override(0.0)
            u = 0.0
        else:
            u = safety.shape_command(res, r, y)
        state = supervisor.state
        enable = state not in STOPPED_STATES
        out = [(profile.command_id, profile.encode_command(u, enable))]
        self.running = enable and state is not _INIT
        sample = _new_sample(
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
            out.append((profile.status_id, profile.encode_status(self.status(res))))
        self._status_countdown = countdown
        return _new_sample(Handled, (self._drain(out) if safety.events else out, sample))

    def _drain(self, out: Outgoing) -> Outgoing:
        if self.safety.events:
            self.events.extend(self.safety.events)
            self.safety.events.clear()
        return out

    # -- no frame needed

    def tick(self, now_s: float) -> Outgoing:
        """Called on every loop iteration: a feedback timeout sends zero torque at once."""
        if self.safety.tick(now_s):
            self.running = False
            return self._drain([self.stop_frame()])
        return []

    def on_bus_state(self, ok: bool) -> Outgoing:
        was = self.safety.state
        self.safety.on_bus(ok)
        if self.safety.state is not was and self.safety.state in STOPPED_STATES:
            self.running = False
            return self._drain([self.stop_frame()])
        return self._drain([])

    def reset(self, now_s: float) -> bool:
        """A fault-reset request (Setpoint bit or ``drivectl reset``)."""
        done = self.safety.request_reset(now_s)
        self._drain([])
        return done

    def _announce(self, fb: DriveFeedback) -> None:
        n = self.drive.control.input_delay_samples
        mode = LATCH_MODES[fb.latch_mode]
        self.events.append(
            f"first feedback: drive announces latch {mode}, input delay {fb.input_delay_samples}"
        )
        if mode != "unknown" and fb.input_delay_samples != n:
            hold = self.drive.service.safety.delay_mismatch == "fallback"
            self.events.append(
                f"{'error' if hold else 'warning'}: control.input_delay_samples is {n} but "
                f"the drive announces {fb.input_delay_samples} ({self.drive.source})"
                + (": FALLBACK, no adaptation until the config is put right" if hold else "")
            )
            if hold:
                self.safety.block_adaptation()

    # -- frames out on their own

    def status(self, res: StepResult | None = None) -> ControllerStatus:
        est = self.loop.estimator
        state = self.safety.supervisor.state
        return _new_sample(  # ControllerStatus, without its Python-level __new__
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
                state is _FALLBACK,
            ),
        )

    def stop_frame(self) -> tuple[int, bytes]:
        """Zero torque, enable off: what goes out on a trip and on shutdown."""
        self.running = False
        return self.profile.command_id, self.profile.encode_command(0.0, False)
