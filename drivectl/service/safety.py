"""The supervisor at work: monitors in, triggers to the table, the command of each state.

No I/O; time is an argument.  ``Safety`` is owned by the Controller, which
asks it per feedback sample what to send (``shape_command``) and on every
loop iteration whether the feedback has timed out (``tick``).
"""

from __future__ import annotations

import math
from enum import IntEnum

from drivectl.codec import DriveFeedback
from drivectl.config import DriveConfig
from drivectl.core.fallback import FallbackPi, PiGains, gains_from_model
from drivectl.core.law import shape
from drivectl.core.loop import AdaptiveLoop, StepResult
from drivectl.core.monitors import BoundContact, EventRate, Excitation, WindowedRms, WindowedShare
from drivectl.core.supervisor import State, Supervisor, Trigger


class FaultCode(IntEnum):  # ControllerStatus.FaultCode
    NONE = 0
    FEEDBACK_TIMEOUT = 1
    INVALID_FRAMES = 2
    OVERSPEED = 3
    BUS = 4
    DRIVE = 5
    RESIDUAL = 6
    BOUND_CONTACT = 7
    SPEED_LIMIT = 8
    STOP_REQUESTED = 9


class Flag(IntEnum):  # bits of the telemetry's "monitors" column
    RESIDUAL = 1
    BOUND_CONTACT = 2
    SATURATION_FREEZE = 4
    LOW_EXCITATION = 8
    STALE_SETPOINT = 16


class Safety:
    def __init__(self, drive: DriveConfig, loop: AdaptiveLoop) -> None:
        cfg = drive.service.safety
        ts = drive.sample_time_s
        self.cfg = cfg
        self.ts = ts
        self.loop = loop
        self.supervisor = Supervisor()
        self.timeout_s = cfg.feedback_timeout_s or 3.0 * ts

        def samples(seconds: float) -> int:
            return max(1, round(seconds / ts))

        self.invalid = EventRate(cfg.invalid_window_s)
        self.residual = WindowedRms(samples(cfg.residual_window_s))
        self.saturation = WindowedShare(samples(cfg.saturation_window_s))
        self.excitation = Excitation(samples(cfg.excitation_window_s))
        self.bound = BoundContact(drive.estimator.bounds)
        self._bound_limit = samples(cfg.bound_contact_s)
        self._trust_limit = samples(cfg.trust_time_s)
        self._pinned = 0
        self._good = 0
        self.trusted = loop.estimator.theta
        self.tau_c_s = cfg.fallback_time_constant_s or 2.0 * drive.reference_time_constant_s
        self.pi = FallbackPi(self._gains(), drive.control.torque_limit, ts)
        self._limit = drive.control.torque_limit
        self._max_step = loop.settings.max_command_step
        self.fault_code = FaultCode.NONE
        self.flags = 0
        self.min_eigenvalue = 0.0
        self.last_feedback_s: float | None = None
        self.last_feedback: DriveFeedback | None = None
        self.bus_ok = True
        self._stop_ref = 0.0
        self._stop_since_s = 0.0
        self._stop_pending = False
        self._u_prev_sent = 0.0
        self._u_good = 0.0
        self._since_outlier = 0
        self._window = samples(cfg.residual_window_s)
        self._k = 0
        self.events: list[str] = []

    # -- triggers

    @property
    def state(self) -> State:
        return self.supervisor.state

    def fire(self, trigger: Trigger, code: FaultCode | None = None) -> bool:
        """Apply a trigger if the table allows it now; log the transition."""
        inputs = {"ramp_mode": self.cfg.stop_mode == "ramp", "cause_gone": self.cause_gone()}
        if not self.supervisor.allowed(trigger, inputs):
            return False
        before = self.supervisor.state
        t = self.supervisor.handle(trigger, inputs)
        if code is not None:
            self.fault_code = code
        elif t.target in (State.INIT, State.ADAPTIVE):
            self.fault_code = FaultCode.NONE
        if t.target is State.STOPPING and before is not State.STOPPING:
            self._stop_pending = True
        if t.target is not before:
            self.events.append(
                f"supervisor: {before.name} -> {t.target.name} on {trigger.value} "
                f"(fault code {self.fault_code.name}): {t.action.value}"
            )
        return True

    def cause_gone(self, now_s: float | None = None) -> bool:
        cause = self.supervisor.cause
        fb = self.last_feedback
        if cause is Trigger.FEEDBACK_LOST:
            return self.last_feedback_s is not None and (
                now_s is None or now_s - self.last_feedback_s <= self.timeout_s
            )
        if cause is Trigger.DRIVE_FAULT:
            return fb is not None and not fb.drive_fault
        if cause is Trigger.BUS_FAULT:
            return self.bus_ok
        if cause is Trigger.INVALID_FLOOD:
            return (
                self.invalid.count(now_s if now_s is not None else 0.0) <= self.cfg.invalid_frames
            )
        if cause is Trigger.OVERSPEED:
            return fb is not None and abs(fb.velocity_rad_s) <= self.cfg.max_speed_rad_s
        return True

    def on_invalid(self, now_s: float, count: int) -> None:
        if count and self.invalid.add(now_s, count) > self.cfg.invalid_frames:
            self.fire(Trigger.INVALID_FLOOD, FaultCode.INVALID_FRAMES)

    def on_bus(self, ok: bool) -> None:
        self.bus_ok = ok
        if not ok:
            self.fire(Trigger.BUS_FAULT, FaultCode.BUS)

    def tick(self, now_s: float) -> bool:
        """True when the feedback has just timed out (send zero torque now)."""
        last = self.last_feedback_s
        if last is not None and now_s - last > self.timeout_s + 1e-9:
            return self.fire(Trigger.FEEDBACK_LOST, FaultCode.FEEDBACK_TIMEOUT)
        return False

    def on_feedback(self, fb: DriveFeedback, now_s: float) -> None:
        self.last_feedback_s = now_s
        self.last_feedback = fb
        if fb.drive_fault or fb.watchdog_tripped:
            self.fire(Trigger.DRIVE_FAULT, FaultCode.DRIVE)
        speed = abs(fb.velocity_rad_s)
        if speed > self.cfg.max_speed_rad_s * (1.0 + self.cfg.overspeed_margin):
            self.fire(Trigger.OVERSPEED, FaultCode.OVERSPEED)
        elif speed > self.cfg.max_speed_rad_s and self.state in (State.ADAPTIVE, State.FALLBACK):
            self.fire(Trigger.STOP, FaultCode.SPEED_LIMIT)

    def request_reset(self, now_s: float) -> bool:
        if self.state in (State.SAFE_STOP, State.FAULT) and self.cause_gone(now_s):
            return self.fire(Trigger.RESET)
        return False

    def request_stop(self) -> None:
        self.fire(Trigger.STOP, FaultCode.STOP_REQUESTED)

    # -- the command of each state

    def start(self) -> None:
        if self.fire(Trigger.START):
            self.loop.estimator.frozen = False

    def shape_command(self, res: StepResult, reference: float, y: float) -> float:
        """The command to send for this sample, given the adaptive law's candidate."""
        self._monitor(res, reference, y)
        state = self.state
        u_prev = self._u_prev_sent
        if state is State.STOPPING and self._stop_pending:
            self._begin_stop(y)
        if state is State.ADAPTIVE:
            u = res.command
        elif state is State.FALLBACK:
            u = shape(self.pi.command(reference, y), u_prev, self._limit, self._max_step)
        elif state is State.STOPPING:
            self._stop_ref = math.copysign(
                max(0.0, abs(self._stop_ref) - self.cfg.stop_decel_rad_s2 * self.ts), self._stop_ref
            )
            u = shape(self.pi.command(self._stop_ref, y), u_prev, self._limit, self._max_step)
            self._stop_since_s += self.ts
            standstill = self._stop_ref == 0.0 and abs(y) < self.cfg.standstill_rad_s
            if standstill or self._stop_since_s > self.cfg.stop_timeout_s:
                self.fire(Trigger.STOPPED)
                u = 0.0
        else:
            u = 0.0
        if u != res.command:
            self.loop.override(u)
        self._u_prev_sent = u
        return u

    def _monitor(self, res: StepResult, reference: float, y: float) -> None:
        state_before = self.state
        est = self.loop.estimator
        flags = 0
        rms = self.residual.add(res.prediction_error)
        self.excitation.add(y, res.applied)
        self._k += 1
        if self._k % 10 == 0:
            self.min_eigenvalue = self.excitation.smallest_eigenvalue()
        if self.residual.full and rms > self.cfg.residual_threshold_rad_s:
            flags |= Flag.RESIDUAL
        pinned = self.bound.pinned(res.a_hat, res.b_hat, res.d_hat)
        self._pinned = self._pinned + 1 if pinned else 0
        if self._pinned > self._bound_limit:
            flags |= Flag.BOUND_CONTACT
        share = self.saturation.add(res.saturated)
        if state_before is State.ADAPTIVE:
            frozen = share > self.cfg.saturation_share
            if frozen:
                flags |= Flag.SATURATION_FREEZE
            est.frozen = frozen
            if flags & Flag.RESIDUAL or flags & Flag.BOUND_CONTACT:
                code = FaultCode.RESIDUAL if flags & Flag.RESIDUAL else FaultCode.BOUND_CONTACT
                self._enter_fallback(code, reference, y)
            elif self._looks_good(res.prediction_error, rms):
                # the last estimates and command the monitors had no doubt about
                self.trusted = est.theta
                self._u_good = self._u_prev_sent
        elif state_before is State.FALLBACK:
            good = self.residual.full and rms < 0.5 * self.cfg.residual_threshold_rad_s
            self._good = self._good + 1 if good and not pinned else 0
            if self._good > self._trust_limit and self.fire(Trigger.TRUST):
                est.frozen = False
        self.flags = flags

    def _looks_good(self, eps: float, rms: float) -> bool:
        """A whole residual window without a prediction error over half the threshold."""
        if abs(eps) > 0.5 * self.cfg.residual_threshold_rad_s:
            self._since_outlier = 0
            return False
        self._since_outlier += 1
        return self._since_outlier >= self._window and rms < 0.5 * self.cfg.residual_threshold_rad_s

    def _enter_fallback(self, code: FaultCode, reference: float, y: float) -> None:
        """Freeze the estimator at the last trusted estimates (the samples that tripped the
        monitor may already have pulled it) and start the PI from the last good command."""
        if self.fire(Trigger.DISTRUST, code):
            est = self.loop.estimator
            est.reset(self.trusted)
            est.frozen = True
            self.pi.gains = self._gains()
            self.pi.bumpless(self._u_good, reference, y)
            self._good = 0

    def _begin_stop(self, y: float) -> None:
        """The SS1-like ramp: from the present speed to zero at stop_decel, through the PI."""
        self._stop_pending = False
        self._stop_ref = y
        self._stop_since_s = 0.0
        self.pi.gains = self._gains()
        self.pi.bumpless(self._u_prev_sent, y, y)

    def _gains(self) -> PiGains:
        cfg = self.cfg
        if cfg.fallback_kp is not None and cfg.fallback_ki is not None:
            return PiGains(cfg.fallback_kp, cfg.fallback_ki)
        a, b, _ = self.trusted
        return gains_from_model(a, b, self.ts, self.tau_c_s)
