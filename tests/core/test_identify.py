"""The identification's fit, pure: on data from known sampled motors (the exact ZOH of the
lesson's motor and others, PRBS torque, noise), a, b and d within 2 % and the delay right
from 5 s of excitation; the confidence intervals hold the truth about as often as they
say; the continuous ratios are the ZOH inverted."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drivectl.core.identify import fit, identify, prbs, ratios
from drivectl.core.zoh import discretize

TS = 0.02
MOTORS = {
    # inertia, friction, torque constant, load
    "lesson": (0.05, 0.2, 0.5, 0.1),
    "light-fast": (0.01, 0.02, 0.3, 0.0),
    "heavy-slow": (0.1, 0.4, 1.2, -0.3),
}


def run(
    motor: tuple[float, float, float, float],
    delay: int,
    seed: int,
    seconds: float = 5.0,
    noise: float = 0.005,
) -> tuple[np.ndarray, np.ndarray, tuple[float, float, float]]:
    """Velocity (measured) and torque of the sampled motor under PRBS around an offset."""
    a, b, d = discretize(*motor, TS)
    n = round(seconds / TS)
    rng = np.random.default_rng(seed)
    u = 0.5 + 0.4 * prbs(n, 5, seed)
    y = np.zeros(n)
    for k in range(n - 1):
        applied = u[k - delay] if k >= delay else 0.0
        y[k + 1] = a * y[k] + b * applied + d + 0.001 * rng.standard_normal()
    measured = y + noise * rng.standard_normal(n)
    return measured, u, (a, b, d)


@pytest.mark.parametrize("name", list(MOTORS))
@pytest.mark.parametrize("delay", [0, 1, 2, 3])
def test_a_b_d_within_2_percent_and_the_delay_right_from_5_s(name: str, delay: int) -> None:
    y, u, (a, b, d) = run(MOTORS[name], delay, seed=7)
    found = identify(y, u, TS)
    assert found.best.delay_samples == delay
    assert found.best.a == pytest.approx(a, rel=0.02)
    assert found.best.b == pytest.approx(b, rel=0.02)
    assert found.best.d == pytest.approx(d, rel=0.02, abs=0.02 * abs(b))
    assert found.best.residual_std == pytest.approx(math.hypot(0.001, 0.005 * 1.4), rel=0.5)


def test_the_95_percent_intervals_hold_the_truth_about_as_often() -> None:
    held = 0
    tries = 40
    for seed in range(tries):
        y, u, truth = run(MOTORS["lesson"], 1, seed, noise=0.0)
        f = fit(y, u, 1)
        held += all(
            abs(value - true) <= half
            for value, true, half in zip((f.a, f.b, f.d), truth, f.half_width_95, strict=True)
        )
    assert held >= 0.8 * tries  # (three intervals together: about 0.95^3 = 86 % of runs)


def test_the_ratios_invert_the_zoh() -> None:
    for inertia, friction, kt, load in MOTORS.values():
        r = ratios(*discretize(inertia, friction, kt, load, TS), TS)
        assert r.friction_per_inertia_1_s == pytest.approx(friction / inertia, rel=1e-9)
        assert r.torque_constant_per_inertia == pytest.approx(kt / inertia, rel=1e-9)
        assert r.load_per_inertia_rad_s2 == pytest.approx(load / inertia, rel=1e-9, abs=1e-12)


def test_bad_input_is_refused() -> None:
    with pytest.raises(ValueError, match="one length"):
        fit([0.0] * 20, [0.0] * 19, 0)
    with pytest.raises(ValueError, match=r"delay must be in 0\.\.3"):
        fit([0.0] * 20, [0.0] * 20, 4)
    with pytest.raises(ValueError, match="too few samples"):
        fit([0.0] * 8, [0.0] * 8, 0)
    with pytest.raises(ValueError, match="a must be > 0"):
        ratios(0.0, 0.1, 0.0, TS)


def test_a_motor_without_friction_has_b_over_ts_per_unit() -> None:
    r = ratios(1.0, 0.1, -0.01, TS)
    assert r.friction_per_inertia_1_s == 0.0
    assert r.torque_constant_per_inertia == pytest.approx(0.1 / TS)
    assert r.load_per_inertia_rad_s2 == pytest.approx(0.01 / TS)


def test_prbs_is_seeded_and_held() -> None:
    s = prbs(100, 5, 3)
    assert set(np.unique(s)) <= {-1.0, 1.0} and len(s) == 100
    assert np.array_equal(s, prbs(100, 5, 3))
    assert all(len(set(s[i : i + 5])) == 1 for i in range(0, 100, 5))


def coulomb_run(
    fc: float, seconds: float = 5.0, seed: int = 3, directions: int = 2
) -> tuple[np.ndarray, np.ndarray, tuple[float, float, float]]:
    """The lesson's motor with Coulomb friction ``fc`` (command units) under PRBS on an
    offset torque of each sign in turn (half the run each): exact ZOH away from zero."""
    a, b, d = discretize(*MOTORS["lesson"], TS)
    n = round(seconds / TS)
    rng = np.random.default_rng(seed)
    sign = np.where(np.arange(n) < n // 2, 1.0, -1.0 if directions == 2 else 1.0)
    u = sign * (0.8 + fc) + 0.4 * prbs(n, 5, seed)
    y = np.zeros(n)
    y[0] = 8.0
    for k in range(n - 1):
        friction = fc * math.copysign(1.0, y[k]) if y[k] else 0.0
        y[k + 1] = a * y[k] + b * (u[k] - friction) + d + 0.001 * rng.standard_normal()
    return y + 0.005 * rng.standard_normal(n), u, (a, b, d)


def test_coulomb_friction_is_told_apart_from_the_load_when_the_run_goes_both_ways() -> None:
    y, u, (_, b, d) = coulomb_run(0.3)
    found = identify(y, u, TS)
    best = found.best
    assert best.coulomb_torque == pytest.approx(0.3, rel=0.02)
    assert abs(best.coulomb_torque - 0.3) <= abs(best.c_half_width_95 / best.b) * 1.5
    assert best.d == pytest.approx(d, rel=0.05)  # the load alone
    assert best.b == pytest.approx(b, rel=0.02)
    inertia, _, kt, _ = MOTORS["lesson"]
    assert found.ratios.coulomb_per_inertia_rad_s2 == pytest.approx(0.3 * kt / inertia, rel=0.03)
    # one way only: no Coulomb term (it is the load's), the load carries it
    y1, u1, _ = coulomb_run(0.3, directions=1)
    one = identify(y1, u1, TS).best
    assert math.isnan(one.c) and math.isnan(one.coulomb_torque)
    assert one.d == pytest.approx(d - b * 0.3, rel=0.05)
    # none there: the term is fitted and near zero
    y0, u0, _ = coulomb_run(0.0)
    zero = identify(y0, u0, TS).best
    assert abs(zero.c) < zero.c_half_width_95 * 2.0
