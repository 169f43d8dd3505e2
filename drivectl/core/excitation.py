"""Identification's experiment, pure: the torque that excites the motor, and what it saw.

The command of sample k, while the supervisor lets the axis run, is

    u[k] = sat(pi(offset - y[k]) + amplitude * level[k])

a slow PI holds the speed near a small offset (away from standstill, where a real motor's
static friction is not the model's viscous one) and a seeded PRBS of +-amplitude, each
level held ``hold_samples``, excites the motor on top of it.  When the speed strays
further than ``guard_rad_s`` from the offset the level points back towards it (the speed
stays well under ``safety.max_speed`` whatever the motor; the supervisor's own stop is the
last line).  The first ``settle_samples`` only hold the offset; after the last excited
sample the experiment is ``finished`` (the controller then stops the axis by its ramp).

``sent`` records what the controller sent: the fit regresses on the commands the drive
got, whatever chose them.  Values in, values out; the time is the sample index.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drivectl.core.fallback import FallbackPi, PiGains
from drivectl.core.identify import MAX_DELAY_SAMPLES, prbs
from drivectl.core.supervisor import State


@dataclass(frozen=True, slots=True)
class ExcitationSettings:
    speed_offset_rad_s: float
    amplitude: float  # torque command units, at most the torque limit
    hold_samples: int  # each PRBS level this long
    settle_samples: int  # the offset alone, before the PRBS
    excite_samples: int  # the samples the fit uses
    guard_rad_s: float  # |y - offset| beyond this: the level points back
    torque_limit: float
    gains: PiGains  # the offset's PI
    sample_time_s: float
    seed: int

    def __post_init__(self) -> None:
        if not 0.0 < self.amplitude <= self.torque_limit:
            raise ValueError(
                f"amplitude must be in (0, torque limit {self.torque_limit:g}], "
                f"got {self.amplitude!r}"
            )
        if self.hold_samples < 1 or self.excite_samples < 10 or self.settle_samples < 0:
            raise ValueError("hold >= 1, excitation >= 10 and settle >= 0 samples")
        if not self.guard_rad_s > 0.0:
            raise ValueError(f"speed guard must be > 0, got {self.guard_rad_s!r}")

    @property
    def samples(self) -> int:
        """The experiment's length: settling and excitation."""
        return self.settle_samples + self.excite_samples


RUNNING = (State.ADAPTIVE, State.FALLBACK)


class Excitation:
    """The experiment of one run: ``command`` per sample, ``sent`` with what went out."""

    __slots__ = (
        "_amplitude",
        "_blank_until",
        "_done",
        "_end",
        "_guard",
        "_levels",
        "_limit",
        "_offset",
        "_pi",
        "_settle",
        "guarded",
        "lost",
        "seen",
        "settings",
        "started",
        "stopped_in",
        "torque",
        "velocity",
    )

    def __init__(self, settings: ExcitationSettings) -> None:
        self.settings = settings
        s = settings
        self._levels = prbs(s.excite_samples, s.hold_samples, s.seed)
        self._pi = FallbackPi(s.gains, s.torque_limit, s.sample_time_s)
        self._offset = s.speed_offset_rad_s
        self._amplitude = s.amplitude
        self._guard = s.guard_rad_s
        self._limit = s.torque_limit
        self._settle = s.settle_samples
        self._end = s.samples
        # the excited samples as the controller saw them (nan: none came)
        self.velocity = np.full(s.excite_samples, math.nan)
        self.torque = np.full(s.excite_samples, math.nan)
        self.lost = 0  # samples a protocol said were lost inside the window
        self.seen = 0  # samples sent so far (the last k + 1)
        self.guarded = 0  # samples the guard turned the level
        self.started = False  # the axis ran (ADAPTIVE or FALLBACK) at some sample
        self.stopped_in: State | None = None  # where the supervisor took it before the end
        self._done = False
        self._blank_until = -1

    @property
    def finished(self) -> bool:
        """Past its last sample, or stopped by the supervisor: nothing more to send."""
        return self._done

    def command(self, k: int, y: float) -> float:
        """The command for sample k (since the loop started) at the measured speed y[k]."""
        u = self._pi.command(self._offset, y)
        j = k - self._settle
        if 0 <= j < len(self._levels):
            level = float(self._levels[j])
            error = y - self._offset
            if (error > self._guard and level > 0.0) or (error < -self._guard and level < 0.0):
                level = -level
                self.guarded += 1
            u += self._amplitude * level
        limit = self._limit
        return min(max(u, -limit), limit)

    def sent(self, k: int, y: float, u: float, state: State, lost: int) -> None:
        """Sample k went out with the command u in ``state`` (the supervisor's after it)."""
        self.seen = k + 1
        if state in RUNNING:
            self.started = True
        elif self.started and not self._done:
            self.stopped_in = state  # the ramp, SAFE_STOP or FAULT: the supervisor's stop
            self._done = True
        if k + 1 >= self._end:
            self._done = True  # (the controller's ramp follows)
        j = k - self._settle
        if not 0 <= j < len(self.torque) or state not in RUNNING or self.stopped_in is not None:
            return
        if lost:
            # the regressions across the gap (any delay the fit tries) pair the wrong samples
            self.lost += lost
            self._blank_until = j + MAX_DELAY_SAMPLES
        self.velocity[j] = math.nan if j <= self._blank_until else y
        self.torque[j] = u

    @property
    def complete(self) -> bool:
        """Every excited sample came while the axis ran (the fit has the whole window)."""
        return bool(np.isfinite(self.torque).all())

    @property
    def taken(self) -> int:
        """The excited samples recorded."""
        return int(np.isfinite(self.torque).sum())
