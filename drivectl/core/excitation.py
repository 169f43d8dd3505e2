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

With ``directions`` 2 the second half of the excitation runs at minus the offset, after
its own settling (twice as long: the speed crosses zero): a friction that changes sign
with the speed (Coulomb's) is then told apart from a load that does not.  The record
leaves out the settling between the halves, and blanks the first samples after it (no
regression pairs a sample before the reversal with one after).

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
    directions: int = 1  # 2: the second half of the excitation at minus the offset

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
        if self.directions not in (1, 2):
            raise ValueError(f"directions must be 1 or 2, got {self.directions!r}")

    @property
    def reversal_samples(self) -> int:
        """The settling between the halves (none with one direction)."""
        return 2 * self.settle_samples if self.directions == 2 else 0

    @property
    def first_half(self) -> int:
        """Excited samples at +offset (all of them with one direction)."""
        return self.excite_samples // 2 if self.directions == 2 else self.excite_samples

    @property
    def samples(self) -> int:
        """The experiment's length: settling, excitation and the reversal's settling."""
        return self.settle_samples + self.excite_samples + self.reversal_samples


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
        "_reversal",
        "_reverse_at",
        "_settle",
        "announced_delay",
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
        self._reverse_at = s.settle_samples + s.first_half  # k: from here minus the offset
        self._reversal = s.reversal_samples
        # the excited samples as the controller saw them (nan: none came)
        self.velocity = np.full(s.excite_samples, math.nan)
        self.torque = np.full(s.excite_samples, math.nan)
        self.lost = 0  # samples a protocol said were lost inside the window
        self.seen = 0  # samples sent so far (the last k + 1)
        self.guarded = 0  # samples the guard turned the level
        self.started = False  # the axis ran (ADAPTIVE or FALLBACK) at some sample
        self.stopped_in: State | None = None  # where the supervisor took it before the end
        self.announced_delay: int | None = None  # the drive's own word on its input delay
        self._done = False
        self._blank_until = -1

    @property
    def finished(self) -> bool:
        """Past its last sample, or stopped by the supervisor: nothing more to send."""
        return self._done

    def _index(self, k: int) -> int:
        """Sample k's place in the excitation's record (out of range: not excited)."""
        if k < self._reverse_at:
            return k - self._settle
        if k < self._reverse_at + self._reversal:
            return -1  # the reversal's settling
        return k - self._settle - self._reversal

    def offset(self, k: int) -> float:
        """The speed the PI holds at sample k."""
        return self._offset if k < self._reverse_at else -self._offset

    def command(self, k: int, y: float) -> float:
        """The command for sample k (since the loop started) at the measured speed y[k]."""
        offset = self.offset(k)
        u = self._pi.command(offset, y)
        j = self._index(k)
        if 0 <= j < len(self._levels):
            level = float(self._levels[j])
            error = y - offset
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
        j = self._index(k)
        if not 0 <= j < len(self.torque) or state not in RUNNING or self.stopped_in is not None:
            return
        if self._reversal and j == self._reverse_at - self._settle:
            self._blank_until = j + MAX_DELAY_SAMPLES  # (the first after the reversal)
        if lost:
            # the regressions across the gap (any delay the fit tries) pair the wrong samples
            self.lost += lost
            self._blank_until = j + MAX_DELAY_SAMPLES
        self.velocity[j] = math.nan if j <= self._blank_until else y
        self.torque[j] = u

    def announced(self, input_delay_samples: int) -> None:
        """The drive announced its input delay (drivectl's protocol does)."""
        self.announced_delay = input_delay_samples

    @property
    def complete(self) -> bool:
        """Every excited sample came while the axis ran (the fit has the whole window)."""
        return bool(np.isfinite(self.torque).all())

    @property
    def taken(self) -> int:
        """The excited samples recorded."""
        return int(np.isfinite(self.torque).sum())
