"""The loop judged by what it does, not by its model: pure, values in, flags out.

The one-step prediction error (the residual monitor) says whether the model predicts the
next sample; a loop can predict one step well and still ring, run away or push against
a jammed shaft (a resonance at a fast sample rate, unmodelled dynamics, a drive in the
wrong mode, a wrong velocity unit).  These monitors look at the loop's behaviour instead:

- ``TRACKING``: the tracking error against the reference model, e = y - y_m, as an RMS
  over a window (and the sample's own error: still there), beyond a threshold scaled to
  the noise and to the reference's motion:
  ``sigmas`` times the error's own quiet level (learnt while the reference is steady and
  the error small: the noise as the loop sees it, a slow average, each sample's share
  capped, and within ``QUIET_CEILING`` of the noise prior) plus ``motion_share`` of the
  RMS of r - y_m over the window (how far the reference model is still from the
  reference: after a step a right loop follows the model, a torque limit or an unmodelled
  lag leaves an error of a share of the step); an error beyond ``RUNAWAY_FACTOR``
  thresholds and larger than ``RUNAWAY_S`` before raises it at once (a runaway);
- ``NO_RESPONSE``: the command at its limit all through a window while the speed does
  not move its way by more than the noise (``sigmas`` quiet levels): a drive not in
  torque mode, a jammed shaft, a velocity read in the wrong unit.

``sigmas`` infinite turns both off (no threshold is ever passed, no speed change is
ever enough): a loop judged by its model alone, as ``tools/robustness.py --ablate``
measures it.
"""

from __future__ import annotations

import math

from drivectl.core.monitors import WindowedRms

TRACKING = 32  # supervisor.Flag.TRACKING
NO_RESPONSE = 64  # supervisor.Flag.NO_RESPONSE
QUIET_S = 5.0  # the quiet level's memory (seconds)
QUIET_CEILING = 2.0  # ... and it stays within this factor of the noise prior
QUIET_MOTION = 0.05  # quiet: |r - y_m| under this share of |r| (the model has caught up)
RUNAWAY_FACTOR = 10.0  # a sample's |e| beyond this many thresholds, and growing: at once
RUNAWAY_S = 0.05  # ... growing over this long


class TrackingMonitor:
    __slots__ = (
        "_direction",
        "_e",
        "_i",
        "_limit",
        "_motion",
        "_motion_share",
        "_n_sat",
        "_rate",
        "_recent",
        "_saturated",
        "_sigma2",
        "_sigma2_ceiling",
        "_sigma2_floor",
        "_sigmas",
        "_start_y",
        "error_rms",
        "threshold",
    )

    def __init__(
        self,
        window: int,
        saturation_window: int,
        noise_prior_rad_s: float,
        sample_time_s: float,
        torque_limit: float,
        sigmas: float = 30.0,
        motion_share: float = 0.1,
    ) -> None:
        """``window`` and ``saturation_window`` in samples; ``noise_prior_rad_s``: the
        quiet level before any is learnt (the estimator's noise prior)."""
        self._e = WindowedRms(window)
        self._motion = WindowedRms(window)
        self._n_sat = max(1, saturation_window)
        self._limit = torque_limit
        self._sigmas = sigmas
        self._recent = [math.inf] * max(2, round(RUNAWAY_S / sample_time_s))  # |e| of late
        self._i = 0
        self._motion_share = motion_share
        self._sigma2 = noise_prior_rad_s * noise_prior_rad_s
        self._sigma2_floor = (noise_prior_rad_s / 10.0) ** 2
        self._sigma2_ceiling = (QUIET_CEILING * noise_prior_rad_s) ** 2
        self._rate = min(1.0, sample_time_s / QUIET_S)
        self._saturated = 0  # samples in a row at the limit, in one direction
        self._direction = 0.0
        self._start_y = 0.0
        self.error_rms = 0.0
        self.threshold = math.inf

    @property
    def quiet_rad_s(self) -> float:
        """The error's learnt quiet level."""
        return math.sqrt(self._sigma2)

    def add(self, y: float, y_model: float, reference: float, command: float) -> int:
        """One sample's measured speed, reference model, reference and the command sent;
        the flags now raised."""
        e = y - y_model
        if not (math.isfinite(e) and math.isfinite(reference) and math.isfinite(command)):
            return 0
        motion = reference - y_model
        e_rms = self._e.add(e)
        m_rms = self._motion.add(motion)
        sigma2 = self._sigma2
        threshold = self._sigmas * math.sqrt(sigma2) + self._motion_share * m_rms
        self.error_rms = e_rms
        self.threshold = threshold
        # the window's RMS beyond the threshold, or a sample far beyond it and further than
        # ``RUNAWAY_S`` before (a runaway is stopped before the window has filled with it;
        # a kick that already decays is left to the window)
        recent = self._recent
        i = self._i
        before = recent[i]
        recent[i] = abs(e)
        self._i = i + 1 if i + 1 < len(recent) else 0
        growing = abs(e) > before
        runaway = abs(e) > RUNAWAY_FACTOR * threshold and growing
        # the window's RMS (and the error still there: a kick the loop has already
        # recovered from is past); in the run's first window, from its half on, the RMS
        # with the samples to come counted as zero, and only if the error grows (a
        # start-up kick that decays is the full window's to judge; a loop that oscillates
        # from its start is not left to run for a whole window)
        window = self._e
        beyond = window.window_rms > threshold and abs(e) > threshold
        bad = runaway or (beyond and (window.full or growing))
        flags = TRACKING if bad else 0
        if abs(motion) <= QUIET_MOTION * abs(reference) + 3.0 * math.sqrt(sigma2) and not flags:
            e2 = min(e * e, 9.0 * sigma2)  # (a misfit cannot teach it to ignore itself fast)
            learnt = sigma2 + self._rate * (e2 - sigma2)
            self._sigma2 = min(max(self._sigma2_floor, learnt), self._sigma2_ceiling)
        return flags | self._response(y, command)

    def _response(self, y: float, command: float) -> int:
        """NO_RESPONSE once the command has been at its limit, one way, for the window
        while the speed moved that way by no more than the noise."""
        if self._sigmas == math.inf:
            return 0
        at_limit = abs(command) >= self._limit * (1.0 - 1e-9)
        direction = math.copysign(1.0, command) if at_limit else 0.0
        if direction == 0.0 or direction != self._direction:
            self._direction = direction
            self._saturated = 1 if direction else 0
            self._start_y = y
            return 0
        self._saturated += 1
        if self._saturated < self._n_sat:
            return 0
        moved = (y - self._start_y) * direction
        if moved > self._sigmas * math.sqrt(self._sigma2):
            self._saturated = 1  # it answers: look again over the next window
            self._start_y = y
            return 0
        return NO_RESPONSE
