"""What a fit's residuals say the model lacks, pure: on data built so that a known fit's
one-step errors are a chosen signal (white noise, a ringing, a ripple locked to the shaft
angle, a dependence on the torque one sample further back), each test sees what is there
and nothing else."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from drivectl.core.diagnose import Coulomb, coulomb, lacks, residuals
from drivectl.core.identify import Fit, fit, prbs

TS = 0.01
N = 1500
FIT = Fit(0, 0.95, 0.5, -0.2, (0.001, 0.002, 0.002), 0.01, N - 1)
Error = Callable[[int, np.ndarray, np.ndarray, float], float]  # (k, y, u, angle) -> e[k]


def motor(error: Error, seed: int = 5, offset: float = 1.4) -> tuple[np.ndarray, np.ndarray]:
    """y[k+1] = a y[k] + b u[k] + d + e[k]: the speed near 10 rad/s under a PRBS torque."""
    rng = np.random.default_rng(seed)
    u = offset + 0.3 * prbs(N, 10, seed)
    y = np.zeros(N)
    y[0] = 10.0
    angle = 0.0
    noise = 0.01 * rng.standard_normal(N)
    for k in range(N - 1):
        e = noise[k] + error(k, y, u, angle)
        y[k + 1] = FIT.a * y[k] + FIT.b * u[k] + FIT.d + e
        angle += 0.5 * (y[k] + y[k + 1]) * TS
    return y, u


def test_the_residuals_are_the_fits_one_step_errors() -> None:
    y, u = motor(lambda k, y, u, angle: 0.0)
    e = residuals(FIT, y, u)
    assert len(e) == N - 1 and float(np.std(e)) == pytest.approx(0.01, rel=0.1)


@pytest.mark.parametrize("seed", range(5))
def test_white_noise_shows_nothing(seed: int) -> None:
    y, u = motor(lambda k, y, u, angle: 0.0, seed)
    assert lacks(FIT, y, u, TS) == (None, None, None, None)


def test_a_ringing_is_a_resonance_at_its_frequency() -> None:
    ring = [0.0, 0.0]
    rng = np.random.default_rng(9)
    r, theta = 0.97, 2.0 * math.pi * 7.0 * TS  # a lightly damped pole pair at 7 Hz

    def error(k: int, y: np.ndarray, u: np.ndarray, angle: float) -> float:
        ring.append(2 * r * math.cos(theta) * ring[-1] - r * r * ring[-2] + 0.01 * rng.normal())
        return ring[-1]

    y, u = motor(error)
    found = lacks(FIT, y, u, TS)
    assert found.resonance is not None and found.harmonic is None
    assert found.resonance.frequency_hz == pytest.approx(7.0, abs=1.6)  # (a bin: 1.56 Hz)


def test_a_ripple_locked_to_the_shaft_angle_is_its_harmonic_not_a_resonance() -> None:
    y, u = motor(lambda k, y, u, angle: 0.03 * math.sin(12 * angle + 0.4))
    found = lacks(FIT, y, u, TS)
    assert found.harmonic is not None and found.harmonic.cycles_per_rev == 12
    assert found.harmonic.amplitude_rad_s == pytest.approx(0.03, rel=0.2)
    assert found.resonance is None  # (its peak in time is the harmonic's)


def test_a_ripple_in_time_at_a_near_constant_speed_is_not_taken_for_the_shaft() -> None:
    y, u = motor(lambda k, y, u, angle: 0.03 * math.sin(2 * math.pi * 19.0 * k * TS))
    found = lacks(FIT, y, u, TS)
    assert found.harmonic is None
    assert found.resonance is not None
    assert found.resonance.frequency_hz == pytest.approx(19.0, abs=1.6)


def test_the_least_squares_fit_of_a_motor_whose_torque_acts_partly_later_shows_a_lag() -> None:
    """A third of the torque acts a sample later than the rest (a lag the delays 0..3 do
    not describe): the fit's own errors show it; the same motor without it shows nothing."""
    for late, seen in ((1.0 / 3.0, True), (0.0, False)):
        y, u = motor(
            lambda k, y, u, angle, late=late: late * FIT.b * (u[k - 1] - u[k]) if k else 0.0
        )
        f = fit(y, u, 0)
        found = lacks(f, y, u, TS)
        assert (found.lag is not None) is seen, found
        assert found.resonance is None and found.harmonic is None
    assert found.lag is None


def test_coulomb_is_judged_only_where_the_fit_misses_no_dynamics() -> None:
    y, u = motor(lambda k, y, u, angle: 0.0)
    clean = lacks(FIT, y, u, TS)
    assert coulomb(FIT, clean) is Coulomb.NOT_FITTED  # (c nan: one direction)
    fitted = FIT._replace(c=-0.1, c_half_width_95=0.01)
    assert coulomb(fitted, clean) is Coulomb.PRESENT
    assert coulomb(fitted._replace(c=-0.015), clean) is Coulomb.NONE  # 3 standard errors
    lagging = clean._replace(lag=(0.02, 0.01))
    assert coulomb(fitted, lagging) is Coulomb.NOT_JUDGED  # type: ignore[arg-type]


def test_errors_in_bursts_are_impacts_and_their_spread_is_no_noise_level() -> None:
    """A jolt every 50 samples (backlash's impact at each torque reversal): the kurtosis
    far above Gaussian noise's 3; the noise alone gives none."""
    y, u = motor(lambda k, y, u, angle: 0.1 if k % 50 == 25 else 0.0)
    found = lacks(fit(y, u, 0), y, u, TS)
    assert found.kurtosis is not None and found.kurtosis > 10.0
    assert found.not_noise and not found.dynamics
    y, u = motor(lambda k, y, u, angle: 0.0)
    assert not lacks(fit(y, u, 0), y, u, TS).not_noise
