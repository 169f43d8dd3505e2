"""What a fit's residuals say the first-order model lacks, pure: identify's warnings.

The fit (``core.identify``) leaves one-step prediction errors that are the noise alone
when the motor is the model.  Four things real mechanisms add show up in them:

- a resonance (a compliant coupling, a belt, a load on a shaft): the errors ring, a peak
  in their spectrum (Welch's average of Hann-windowed periodograms, Welch 1967) far above
  its median;
- cogging or an eccentric encoder: the errors follow the shaft angle, at a whole number
  of cycles per revolution (the angle is the integrated speed; the errors projected on
  cos and sin of N times it, per stretch of contiguous samples, against what noise alone
  would give there);
- a lag or dynamics the input delays 0..3 do not explain (a torque loop's lag, a filter,
  an unmodelled mode): the errors still depend on the speed and torque one sample
  further back (a second-order regression of them explains a part noise cannot);
- impacts or slips (backlash, a loose coupling, a slipping belt): the errors come in
  bursts, their kurtosis far above the 3 of Gaussian noise (an encoder's quantization
  brings it down, not up).

Each test is a ratio to what noise of the errors' own spread would give, with a threshold
noise alone reaches less than once in ten thousand runs (the spectral peak: 12 times the
median where the measured noise's own colour reached 5 on the shipped scenarios), and a
share of the errors' power that matters (an effect too small to hurt the loop is not
reported).
Values in, values out.
"""

from __future__ import annotations

import math
from enum import IntEnum
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from drivectl.core.identify import Z95, Fit

Array = npt.NDArray[np.float64]

SEGMENTS = 8  # Welch's segments (half-overlapped: 15 averaged), a power of 2 long each
MIN_SEGMENT = 32  # samples: fewer errors than 4 segments' are too few to judge
PEAK_RATIO = 12.0  # a spectral bin this far above the median of the spectrum
HARMONIC_Z2 = 30.0  # |projection|^2 over its noise expectation: chance exp(-30) per N
LAG_Z2 = 10.0  # the second-order regression's F statistic (2 terms: chance about e^-10)
MIN_SHARE = 0.1  # each effect explains at least this share of the errors' power
MAX_HARMONIC = 64  # cycles per revolution looked at
BURST_KURTOSIS = 5.0  # Gaussian noise 3 (its spread over 250 errors 0.3; 1.8 uniform)


class Resonance(NamedTuple):
    frequency_hz: float
    ratio: float  # the peak over the spectrum's median
    share: float  # of the errors' power, near the peak


class Harmonic(NamedTuple):
    cycles_per_rev: int
    amplitude_rad_s: float  # of the errors' ripple at that harmonic
    share: float
    frequency_hz: float  # in time, at the run's typical speed


class Lag(NamedTuple):
    spread_rad_s: float  # the fit's one-step errors
    spread_second_order_rad_s: float  # with the speed and torque one sample further back


def bursts(errors: Array) -> float | None:
    """The errors' kurtosis where it shows bursts (None: noise-like)."""
    e = errors[np.isfinite(errors)]
    if len(e) < 4 * MIN_SEGMENT:
        return None
    e = e - e.mean()
    power = float(np.mean(e * e))
    if not power > 0.0:
        return None
    kurtosis = float(np.mean(e**4)) / power**2
    return kurtosis if kurtosis > BURST_KURTOSIS else None


def residuals(f: Fit, velocity: Array, torque: Array) -> Array:
    """e[k] = y[k+1] - (a y[k] + b u[k-n] + d + c sign y[k]), nan where a sample is
    missing (e[k] for k = n .. len - 2, index k - n)."""
    y = np.asarray(velocity, dtype=float)
    u = np.asarray(torque, dtype=float)
    n = f.delay_samples
    y_k = y[n:-1]
    predicted = f.a * y_k + f.b * u[: len(u) - 1 - n] + f.d
    if math.isfinite(f.c):
        predicted = predicted + f.c * np.sign(y_k)
    return np.asarray(y[n + 1 :] - predicted, dtype=float)


def resonance(errors: Array, sample_time_s: float) -> Resonance | None:
    """A peak in the errors' spectrum (above the lowest bins, which a slow drift fills)."""
    e = np.where(np.isfinite(errors), errors, 0.0)
    if len(e) < 4 * MIN_SEGMENT:
        return None
    seg = segment(len(e))
    window = np.hanning(seg)
    parts = [e[i : i + seg] for i in range(0, len(e) - seg + 1, seg // 2)]
    power = np.mean([np.abs(np.fft.rfft(window * (p - p.mean()))) ** 2 for p in parts], axis=0)
    bins = power[2:]  # (0 and the first: the mean and a drift)
    median = float(np.median(bins))
    if not median > 0.0:
        return None
    peak = int(np.argmax(bins))
    ratio = float(bins[peak]) / median
    near = float(bins[max(peak - 1, 0) : peak + 2].sum())
    share = near / float(bins.sum() + power[1])
    if ratio < PEAK_RATIO or share < MIN_SHARE:
        return None
    return Resonance((peak + 2) / (seg * sample_time_s), ratio, share)


def segment(samples: int) -> int:
    """Welch's segment for ``samples`` errors: the longest power of 2 that gives
    ``SEGMENTS`` of them (the finest resolution with the spread averaged down)."""
    return max(MIN_SEGMENT, 1 << max(int(samples // SEGMENTS).bit_length() - 1, 0))


def shaft_harmonic(errors: Array, velocity: Array, f: Fit, sample_time_s: float) -> Harmonic | None:
    """The errors' strongest component at N cycles per revolution of the shaft angle."""
    y = np.asarray(velocity, dtype=float)
    n = f.delay_samples
    speed = y[n:-1]  # the speed of each error's sample
    ok = np.isfinite(errors) & np.isfinite(speed)
    if ok.sum() < 4 * MIN_SEGMENT:
        return None
    sigma2 = float(np.mean(errors[ok] ** 2))
    # contiguous stretches: the angle is known only up to a constant across a gap
    edges = np.flatnonzero(np.diff(np.concatenate(([0], ok.astype(int), [0]))))
    stretches = [
        (int(a), int(b))
        for a, b in zip(edges[::2], edges[1::2], strict=True)
        if b - a >= MIN_SEGMENT
    ]
    if not stretches:
        return None
    # the angle by the trapezoid rule, and the time, of each stretch
    angles = [_integral(speed[a:b], sample_time_s) for a, b in stretches]
    times = [np.arange(b - a) * sample_time_s for a, b in stretches]
    parts = [errors[a:b] for a, b in stretches]
    best = max(
        (_projection(parts, [n * x for x in angles], sigma2), n) for n in range(1, MAX_HARMONIC + 1)
    )
    (z2, amplitude), cycles = best
    share = 0.5 * amplitude**2 / sigma2
    if z2 < HARMONIC_Z2 or share < MIN_SHARE:
        return None
    # at a near constant speed a ringing in time also follows the angle: the shaft's, only
    # if no frequency near the harmonic's explains more
    at = float(np.median(np.abs(speed[ok]))) * cycles / (2.0 * math.pi)
    longest = max(b - a for a, b in stretches) * sample_time_s
    grid = np.arange(0.6 * at, 1.4 * at, 0.25 / longest)
    in_time = max(
        (_projection(parts, [2.0 * math.pi * f * t for t in times], sigma2)[0] for f in grid),
        default=0.0,
    )
    if in_time >= z2:
        return None
    return Harmonic(cycles, amplitude, share, at)


def _integral(w: Array, sample_time_s: float) -> Array:
    return np.asarray(sample_time_s * (np.cumsum(w) - 0.5 * (w + w[0])), dtype=float)


def _projection(parts: list[Array], phases: list[Array], sigma2: float) -> tuple[float, float]:
    """The errors' component along cos and sin of the phases: over what noise alone gives
    (E |c|^2 = m sigma^2 for m samples), and its amplitude (RMS over the stretches)."""
    z2 = 0.0
    amp2 = 0.0
    count = 0
    for e, phase in zip(parts, phases, strict=True):
        m = len(e)
        c = complex(np.dot(e, np.cos(phase)), np.dot(e, np.sin(phase)))
        z2 += abs(c) ** 2 / (m * sigma2)
        amp2 += (2.0 * abs(c) / m) ** 2 * m
        count += m
    return z2, math.sqrt(amp2 / count)


def unexplained_lag(errors: Array, velocity: Array, torque: Array, f: Fit) -> Lag | None:
    """The least-squares fit's errors (orthogonal to its own regressors) regressed on the
    speed and torque one sample further back: a significant, sizeable part explained (an F
    test on the two terms) is dynamics the delay did not cover.  (Not a joint regression
    with the fit's own: that one also models the measurement noise's correlation between
    neighbouring errors, a fifth of their power with no lag at all.)"""
    y = np.asarray(velocity, dtype=float)
    u = np.asarray(torque, dtype=float)
    n = f.delay_samples
    # error k - n is of sample k (k from n + 1 here); its extra regressors y[k-1], u[k-n-1]
    k = np.arange(n + 1, len(y) - 1)
    e = errors[k - n]
    extra = np.column_stack((y[k - 1], u[k - n - 1]))
    ok = np.isfinite(e) & np.isfinite(extra).all(axis=1)
    e = e[ok]
    extra = extra[ok]
    rows = len(e)
    if rows < 4 * MIN_SEGMENT:
        return None
    phi = np.column_stack((extra - extra.mean(axis=0), np.ones(rows)))
    before = float(e @ e)
    theta, *_ = np.linalg.lstsq(phi, e, rcond=None)
    left = e - phi @ theta
    after = float(left @ left)
    if not after > 0.0:
        return None
    f_stat = (before - after) / 2.0 / (after / max(rows - 3, 1))
    if f_stat < LAG_Z2 or (before - after) < MIN_SHARE * before:
        return None
    return Lag(math.sqrt(before / rows), math.sqrt(after / rows))


class Lacks(NamedTuple):
    """What the residuals show the model lacks (None: not seen)."""

    resonance: Resonance | None
    harmonic: Harmonic | None
    lag: Lag | None
    kurtosis: float | None = None  # of errors that come in bursts

    @property
    def dynamics(self) -> bool:
        """A resonance or a lag: the fit's (a, b, d) describe the motor only roughly."""
        return self.resonance is not None or self.lag is not None

    @property
    def not_noise(self) -> bool:
        """The errors are more than the noise in their power or their shape: their spread
        is no noise level (a cogging ripple is a known share, and leaves the rest)."""
        return self.dynamics or self.kurtosis is not None


class Coulomb(IntEnum):
    NOT_FITTED = 0  # one direction: it is part of the load
    NONE = 1  # fitted, not told apart from zero
    PRESENT = 2
    NOT_JUDGED = 3  # fitted, but the fit misses dynamics: a biased b moves it too
    AIDING = 4  # fitted beyond noise, but helping the motion: no friction does that


COULOMB_Z = 4.0  # present when beyond this many standard errors (about 2 half-widths)


def lacks(f: Fit, velocity: Array, torque: Array, sample_time_s: float) -> Lacks:
    """The four tests on the fit's errors; a spectral peak a shaft harmonic explains is
    the harmonic's (at a near constant speed cogging rings in time too)."""
    errors = residuals(f, velocity, torque)
    harmonic = shaft_harmonic(errors, velocity, f, sample_time_s)
    ring = resonance(errors, sample_time_s)
    if ring is not None and harmonic is not None:
        at = harmonic.frequency_hz
        if abs(ring.frequency_hz - at) <= 0.4 * at:
            ring = None
    lag = unexplained_lag(errors, velocity, torque, f)
    # (a lag or a ringing makes bursts at each torque step too: said once, as itself)
    burst = bursts(errors) if ring is None and lag is None else None
    return Lacks(ring, harmonic, lag, burst)


def coulomb(f: Fit, found: Lacks) -> Coulomb:
    if not math.isfinite(f.c):
        return Coulomb.NOT_FITTED
    if found.dynamics:
        return Coulomb.NOT_JUDGED
    z = abs(f.c) / (f.c_half_width_95 / Z95) if f.c_half_width_95 > 0.0 else math.inf
    if z <= COULOMB_Z:
        return Coulomb.NONE
    return Coulomb.PRESENT if f.coulomb_torque > 0.0 else Coulomb.AIDING
