"""Commissioning by identification, the pure part: a batch least-squares fit of the sampled
motor y[k+1] = a y[k] + b u[k-n] + d to recorded velocity and torque, for each input delay
n in 0..3, the delay chosen by the data (the smallest residual variance: the fits have the
same number of parameters), with 95 % confidence intervals, the residual noise, and the
continuous-time ratios a user can hold against a datasheet (only ratios to the inertia
can be told from velocity and torque: B/J, Kt/J, load/J).  Values in, values out.

Where the speed has both signs (the experiment ran in both directions) the regression has
a fourth term, c sign(y[k]): Coulomb friction, a torque against the motion of constant
size, which one direction cannot tell from a constant load.  It is fitted at speeds away
from zero only (the experiment's): across zero a real motor's friction is stiction and
Stribeck's curve, which no sign term describes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from drivectl.core.law import friction_sign

Samples = Sequence[float] | npt.NDArray[np.float64]

MAX_DELAY_SAMPLES = 3
MIN_ROWS = 10  # regression rows a fit needs
BOTH_WAYS_SHARE = 0.2  # the Coulomb term is fitted when this share of rows turns either way
Z95 = 1.96


class Fit(NamedTuple):
    delay_samples: int
    a: float
    b: float
    d: float
    half_width_95: tuple[float, float, float]  # of a, b, d (normal approximation)
    residual_std: float  # rad/s: the one-step prediction error's spread
    samples: int  # regression rows
    c: float = math.nan  # the Coulomb term's coefficient (nan: one direction, not fitted)
    c_half_width_95: float = math.nan

    @property
    def coulomb_torque(self) -> float:
        """The Coulomb friction in command units (-c / b: the command that just balances
        it); nan where it was not fitted."""
        return -self.c / self.b if self.b else math.nan


class Ratios(NamedTuple):
    """The continuous motor J dw/dt = Kt u - B w - load, as ratios to J."""

    friction_per_inertia_1_s: float  # B/J
    torque_constant_per_inertia: float  # Kt/J, rad/s^2 per command unit
    load_per_inertia_rad_s2: float  # load/J
    coulomb_per_inertia_rad_s2: float = math.nan  # Fc/J (nan: not fitted)


class Identification(NamedTuple):
    best: Fit
    fits: tuple[Fit, ...]  # one per delay tried, in order
    ratios: Ratios
    sample_time_s: float


def fit(velocity: Samples, torque: Samples, delay_samples: int) -> Fit:
    """The least-squares (a, b, d) of the model with ``delay_samples`` of input delay, from
    samples k where velocity[k] and torque[k] were taken together; a row with a nan in it
    (a sample that did not come) is left out."""
    y = np.asarray(velocity, dtype=float)
    u = np.asarray(torque, dtype=float)
    if y.shape != u.shape or y.ndim != 1:
        raise ValueError("velocity and torque must be 1-D and of one length")
    n = delay_samples
    if not 0 <= n <= MAX_DELAY_SAMPLES:
        raise ValueError(f"delay must be in 0..{MAX_DELAY_SAMPLES}, got {n}")
    start = n  # the first k with u[k - n]
    target = y[start + 1 :]
    y_k = y[start:-1]
    columns = [y_k, u[: len(u) - 1 - n][: len(target)], np.ones(len(target))]
    keep = np.isfinite(target) & np.isfinite(np.column_stack(columns)).all(axis=1)
    signs = np.sign(y_k[keep])
    fewer = min(int(np.sum(signs > 0.0)), int(np.sum(signs < 0.0)))
    both = fewer >= max(MIN_ROWS, BOTH_WAYS_SHARE * len(signs))  # (a sign near zero: noise)
    if both:
        columns.append(np.sign(y_k))
    phi = np.column_stack(columns)[keep]
    target = target[keep]
    rows = len(target)
    width = phi.shape[1]
    if rows < MIN_ROWS:
        raise ValueError(f"too few samples to fit: {rows} rows")
    theta, *_ = np.linalg.lstsq(phi, target, rcond=None)
    residual = target - phi @ theta
    dof = max(rows - width, 1)
    variance = float(residual @ residual) / dof
    covariance = variance * np.linalg.pinv(phi.T @ phi)
    half = [Z95 * math.sqrt(max(float(covariance[i, i]), 0.0)) for i in range(width)]
    return Fit(
        n,
        float(theta[0]),
        float(theta[1]),
        float(theta[2]),
        (half[0], half[1], half[2]),
        math.sqrt(variance),
        rows,
        float(theta[3]) if both else math.nan,
        half[3] if both else math.nan,
    )


def ratios(a: float, b: float, d: float, sample_time_s: float, c: float = math.nan) -> Ratios:
    """The continuous ratios of a sampled (a, b, d) and Coulomb term c (the exact ZOH
    inverted); a = 1 is a motor without friction, and a fit a little over 1 (a motor with
    hardly any) gives a small negative B/J, as the data say."""
    if not a > 0.0:
        raise ValueError(f"a must be > 0, got {a!r}")
    x = -math.log(a)  # B Ts / J
    # b = Kt/J * gain and d = -load/J * gain, gain = Ts (1 - exp(-x)) / x (Ts at x = 0);
    # a constant torque against the motion enters like the load (c = -Fc/J * gain)
    gain = sample_time_s * (1.0 - 0.5 * x if abs(x) < 1e-8 else -math.expm1(-x) / x)
    return Ratios(x / sample_time_s, b / gain, -d / gain, -c / gain)


def identify(velocity: Samples, torque: Samples, sample_time_s: float) -> Identification:
    """Fits for every delay 0..3; the best by residual variance."""
    fits = tuple(fit(velocity, torque, n) for n in range(MAX_DELAY_SAMPLES + 1))
    best = min(fits, key=lambda f: f.residual_std)
    found = ratios(best.a, best.b, best.d, sample_time_s, best.c)
    return Identification(best, fits, found, sample_time_s)


def prbs(samples: int, hold_samples: int, seed: int) -> np.ndarray:
    """A pseudo-random binary sequence of +-1, each level held ``hold_samples`` (its
    spectrum flat up to about 1 / (2 hold Ts)); seeded, so that a run is repeatable."""
    rng = np.random.default_rng(seed)
    levels = rng.integers(0, 2, size=samples // max(hold_samples, 1) + 1) * 2 - 1
    return np.repeat(levels, max(hold_samples, 1))[:samples].astype(float)


def free_run(f: Fit, torque: Samples, y0: float) -> np.ndarray:
    """The fitted model driven by the recorded torque alone from y0 (no measurement
    after the first): how well it explains the run, the fit plot's check."""
    u = np.asarray(torque, dtype=float)
    y = np.empty(len(u))
    y[0] = y0
    n = f.delay_samples
    coulomb = f.c if math.isfinite(f.c) else 0.0
    for k in range(len(u) - 1):
        applied = u[k - n] if k >= n and math.isfinite(u[k - n]) else 0.0
        y[k + 1] = f.a * y[k] + f.b * applied + f.d + coulomb * friction_sign(y[k])
    return y
