"""The daemon's per-sample path, shared by ``drivectl run`` and ``drivectl sim``.

Frames in, frames out; the time comes in as an argument; no I/O.  Per valid
DriveFeedback frame: validate (the codec) -> one step of the core loop ->
encode the TorqueCommand.  The estimator's update for sample k completes when
y[k+1] arrives (``AdaptiveLoop.step``).

No torque is sent before valid feedback has arrived and the drive reports
itself enabled: until then the controller answers with zero torque and the
enable bit it wants (``enable: on_start`` at once, ``on_setpoint`` when a
Setpoint frame asks).  A drive fault or a tripped command watchdog is
acknowledged with enable off, so that the drive can be re-enabled.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from drivectl.build import make_loop
from drivectl.codec import LATCH_MODES, ControllerStatus, DrivectlProfile, DriveFeedback
from drivectl.config import DriveConfig
from drivectl.core.loop import StepResult
from drivectl.service.reference_source import ReferenceSource

STATE_INIT = 0
STATE_ADAPTIVE = 1

Outgoing = list[tuple[int, bytes]]


class Sample(NamedTuple):
    """One processed feedback sample (a telemetry row)."""

    k: int
    time_s: float  # k * sample_time since the loop started
    reference: float
    velocity_measured: float
    result: StepResult


class Controller:
    __slots__ = (
        "_ack_pending",
        "_ahead",
        "_lost_seen",
        "_on_setpoint",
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
        "samples",
        "ts",
    )

    def __init__(
        self, drive: DriveConfig, profile: DrivectlProfile, reference: ReferenceSource
    ) -> None:
        self.drive = drive
        self.profile = profile
        self.reference = reference
        self.loop = make_loop(drive)
        self.ts = drive.sample_time_s
        self._ahead = drive.control.input_delay_samples
        self.k = 0
        self.running = False
        self.samples: list[Sample] = []
        self.events: list[str] = []  # things worth one log line, drained by the shell
        self.feedback: DriveFeedback | None = None
        self._lost_seen = 0
        self._ack_pending = False
        self._on_setpoint = drive.service.enable == "on_setpoint"
        self._status_every = max(1, round(1.0 / (drive.service.status_rate_hz * self.ts)))
        self._status_countdown = 0

    # -- frames in

    def on_frame(self, can_id: int, data: bytes, now_s: float) -> Outgoing:
        profile = self.profile
        if can_id == profile.feedback_id:
            return self._on_feedback(data, now_s)
        if can_id == profile.setpoint_id:
            sp = profile.decode_setpoint(can_id, data)
            if sp is not None:
                self.reference.on_setpoint(sp, now_s)
        return []

    def _on_feedback(self, data: bytes, now_s: float) -> Outgoing:
        profile = self.profile
        fb = profile.decode_feedback(profile.feedback_id, data)
        if fb is None:
            return []
        if self.feedback is None:
            self._announce(fb)
        self.feedback = fb
        if fb.drive_fault or fb.watchdog_tripped:
            if not self._ack_pending:
                cause = "a fault" if fb.drive_fault else "its command watchdog tripped"
                self.events.append(f"drive reports {cause}: torque off, acknowledging")
            self._ack_pending = True
            return self._idle(False)
        self._ack_pending = False
        want = self.reference.enable_request if self._on_setpoint else True
        if not want or not fb.enabled:
            return self._idle(want)
        if not self.running:
            self.running = True
            self.k = 0
            self.loop.reset()
            self.events.append("drive enabled: adaptive loop running")
        if profile.feedback_lost != self._lost_seen:
            self._lost_seen = profile.feedback_lost
            self.loop.gap()
        k = self.k
        r, r_ahead = self.reference.at(k, now_s)
        res = self.loop.step(fb.velocity_rad_s, r, r_ahead)
        out = [(profile.command_id, profile.encode_command(res.command, True))]
        self.samples.append(Sample(k, k * self.ts, r, fb.velocity_rad_s, res))
        self.k = k + 1
        countdown = self._status_countdown - 1
        if countdown <= 0:
            countdown = self._status_every
            out.append((profile.status_id, profile.encode_status(self.status(res))))
        self._status_countdown = countdown
        return out

    def _idle(self, enable: bool) -> Outgoing:
        if self.running:
            self.running = False
            self.events.append("loop stopped: zero torque")
        return [(self.profile.command_id, self.profile.encode_command(0.0, enable))]

    def _announce(self, fb: DriveFeedback) -> None:
        n = self.drive.control.input_delay_samples
        mode = LATCH_MODES[fb.latch_mode]
        self.events.append(
            f"first feedback: drive announces latch {mode}, input delay {fb.input_delay_samples}"
        )
        if mode != "unknown" and fb.input_delay_samples != n:
            self.events.append(
                f"warning: control.input_delay_samples is {n} but the drive announces "
                f"{fb.input_delay_samples} ({self.drive.source})"
            )

    # -- frames out on their own

    def status(self, res: StepResult | None = None) -> ControllerStatus:
        est = self.loop.estimator
        return ControllerStatus(
            state=STATE_ADAPTIVE if self.running else STATE_INIT,
            fault_code=0,
            a_hat=est.a,
            b_hat=est.b,
            d_hat=est.d,
            adapting=bool(res is not None and res.adapted),
            frozen=est.frozen,
            saturated=bool(res is not None and res.saturated),
            fallback=False,
        )

    def stop_frame(self) -> tuple[int, bytes]:
        """Zero torque, enable off: what goes out on shutdown."""
        self.running = False
        return self.profile.command_id, self.profile.encode_command(0.0, False)

    def prediction_error_rms(self, last: int) -> float:
        eps = [s.result.prediction_error for s in self.samples[-last:]]
        eps = [e for e in eps if math.isfinite(e)]
        return math.sqrt(sum(e * e for e in eps) / len(eps)) if eps else math.nan
