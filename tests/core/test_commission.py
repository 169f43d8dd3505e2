"""From an identification to config keys, pure: the steps of a profile, the fastest
reference model the torque limit follows (checked against the law itself), the bounds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drivectl.core.commission import (
    HEADROOM,
    bounds,
    fastest_time_constant,
    ranges,
    steps_of,
    suggest,
)
from drivectl.core.identify import identify, prbs
from drivectl.core.law import certainty_equivalent
from drivectl.core.reference import Constant, ReferenceProfile, Segment, Sine, Sines
from drivectl.core.zoh import DiscretePlant, discretize

TS = 0.02
LESSON = DiscretePlant(*discretize(0.02, 0.08, 0.5, 0.04, TS))


def test_the_steps_of_a_profile_are_its_jumps() -> None:
    profile = ReferenceProfile(
        (
            Segment(2.0, Constant(0.0)),
            Segment(8.0, Constant(6.0)),
            Segment(14.0, Constant(10.0)),
            Segment(20.0, Constant(4.0)),
            Segment(math.inf, Sines(7.0, (Sine(2.0, 0.4),))),
        )
    )
    # (no step from rest to 0; the sine starts at its offset: a step 4 -> 7)
    assert steps_of(profile, TS) == ((0.0, 6.0), (6.0, 10.0), (10.0, 4.0), (4.0, 7.0))


def _first_command(theta: DiscretePlant, tau_s: float, w0: float, w1: float) -> float:
    a_m = math.exp(-TS / tau_s)
    return certainty_equivalent(w0, w1, *theta, a_m, 1.0 - a_m, 1e-6)


def test_the_fastest_time_constant_puts_the_binding_steps_first_command_at_the_headroom() -> None:
    steps = ((0.0, 6.0), (6.0, 10.0), (10.0, 4.0))
    tau = fastest_time_constant(LESSON, TS, 5.0, steps)
    assert tau is not None
    firsts = [_first_command(LESSON, tau, w0, w1) for w0, w1 in steps]
    assert max(abs(u) for u in firsts) == pytest.approx(HEADROOM * 5.0, rel=1e-9)
    faster = [_first_command(LESSON, 0.9 * tau, w0, w1) for w0, w1 in steps]
    assert max(abs(u) for u in faster) > HEADROOM * 5.0
    # and the law's commands after the first shrink while the model is faster than the motor
    a_m = math.exp(-TS / tau)
    y, worst = 0.0, 0.0
    for _ in range(200):
        u = certainty_equivalent(y, 6.0, *LESSON, a_m, 1.0 - a_m, 1e-6)
        worst = max(worst, abs(u))
        y = LESSON.a * y + LESSON.b * u + LESSON.d
    assert worst == pytest.approx(abs(firsts[0]), rel=1e-9)


def test_no_time_constant_when_the_limit_cannot_hold_the_top_speed() -> None:
    # the lesson's motor holds (Kt u - load) / B: at 0.7 x 5 units 21.4 rad/s
    assert fastest_time_constant(LESSON, TS, 5.0, ((0.0, 21.0),)) is not None
    assert fastest_time_constant(LESSON, TS, 5.0, ((0.0, 22.0),)) is None
    assert fastest_time_constant(LESSON, TS, 5.0, ()) is None


def test_the_bounds_hold_the_fit_its_interval_and_the_motor_changed_within_the_margin() -> None:
    rng = np.random.default_rng(5)
    u = 1.0 + 0.5 * prbs(250, 5, 5)
    y = np.zeros(250)
    for k in range(249):
        y[k + 1] = LESSON.a * y[k] + LESSON.b * u[k] + LESSON.d + 0.002 * rng.standard_normal()
    found = identify(y, u, TS)
    r = ranges(found, torque_limit=5.0)
    box = bounds(r, TS)
    s = suggest(found, 5.0, ((0.0, 6.0),))
    assert s.bounds == box and box.contains(*s.initial) and box.contains(*LESSON)
    best = found.best
    for value, half, lo, hi in zip(
        (best.a, best.b),
        best.half_width_95[:2],
        (box.a_min, box.b_min),
        (box.a_max, box.b_max),
        strict=True,
    ):
        assert lo < value - half and value + half < hi
    # the payload 3.5 times the inertia, the load 10 times: still inside
    assert box.contains(*discretize(0.07, 0.08, 0.5, 0.4, TS))
    assert not box.contains(*discretize(0.2, 0.08, 0.5, 0.04, TS))  # 10 times: outside
    assert s.input_delay_samples == 0
    assert s.dead_zone_rad_s == pytest.approx(2.0 * best.residual_std)
    assert s.initial_spread == pytest.approx(best.half_width_95)


def test_a_fit_without_friction_still_gets_a_box_of_some_width_in_a() -> None:
    """A fit at a >= 1 beyond its interval (no friction seen, or a misfit: Rohrs' plant at
    1 ms fits a = 1.0000) used to give B/J the range [0, 0] and a box of no width in a,
    which rls refused at start-up ('initial covariance must be > 0')."""
    from drivectl.core.identify import Fit, Identification, Ratios

    best = Fit(3, 1.0001, 0.005, -5e-5, (2e-5, 3e-4, 2e-4), 0.01, 5000)
    found = Identification(best, (best,), Ratios(-0.1, 5.0, 0.05), 0.001)
    r = ranges(found, 5.0)
    assert r.friction_per_inertia_1_s[1] > r.friction_per_inertia_1_s[0] >= 0.0
    box = bounds(r, 0.001)
    assert box.a_max - box.a_min > 1e-6
