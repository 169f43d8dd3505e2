"""Recursive least squares: convergence, covariance health, projection, reset, jumps."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drivectl.core.rls import RecursiveLeastSquares, default_covariance
from drivectl.core.zoh import DiscretePlant, ParameterBox

BOX = ParameterBox(0.0, 0.9995, 0.05, 1.50, -1.50, 1.50)
TRUE = DiscretePlant(0.923, 0.481, -0.038)
START = DiscretePlant(0.80, 0.35, 0.0)


def make(**kw: float) -> RecursiveLeastSquares:
    return RecursiveLeastSquares(0.998, 0.015, BOX, START, default_covariance(BOX), **kw)  # type: ignore[arg-type]


def covariance(est: RecursiveLeastSquares) -> np.ndarray:
    p00, p01, p02, p11, p12, p22 = est.covariance
    return np.array([[p00, p01, p02], [p01, p11, p12], [p02, p12, p22]])


def feed(est: RecursiveLeastSquares, plant: DiscretePlant, n: int, rng: random.Random) -> None:
    y = 0.0
    for _ in range(n):
        u = rng.uniform(-2.0, 2.0)
        y_next = plant.a * y + plant.b * u + plant.d
        est.update(y, u, y_next)
        y = y_next


def test_exact_convergence_on_noise_free_exciting_data() -> None:
    est = make()
    rng = random.Random(1)
    feed(est, TRUE, 5, rng)
    assert tuple(est.theta) == pytest.approx(tuple(TRUE), abs=1e-3)  # three samples for three
    feed(est, TRUE, 2000, rng)  # and exact once forgetting has worn the prior away (its
    assert tuple(est.theta) == pytest.approx(tuple(TRUE), abs=1e-6)  # weight: 1e-4 of a sample)
    assert est.changes == 0  # the first samples' large errors are no jump (P was large)


def test_covariance_stays_symmetric_positive_definite_and_bounded_for_two_hours_at_rest() -> None:
    est = make()
    feed(est, TRUE, 50, random.Random(2))
    rng = random.Random(3)
    y = 5.0
    for _ in range(2 * 3600 * 50):  # two hours at 20 ms, constant command: no excitation
        u = 0.9
        y_next = TRUE.a * y + TRUE.b * u + TRUE.d + rng.gauss(0.0, 0.004)
        est.update(y, u, y_next)
        y = y_next
    p = covariance(est)
    assert np.allclose(p, p.T)
    eigen = np.linalg.eigvalsh(p)
    assert eigen.min() > 0.0
    assert np.trace(p) <= est.trace_max * (1 + 1e-12)
    assert np.trace(p) >= est.trace_min * (1 - 1e-12)
    assert BOX.contains(*est.theta)
    # still predicting well at that operating point
    assert abs(est.a * 5.0 + est.b * 0.9 + est.d - (TRUE.a * 5.0 + TRUE.b * 0.9 + TRUE.d)) < 0.05


def test_a_plant_jump_is_detected_at_once_and_learnt_within_ten_samples() -> None:
    est = make()
    rng = random.Random(4)
    feed(est, TRUE, 200, rng)
    assert est.changes == 0  # no false alarm on clean data
    after = DiscretePlant(0.939, 0.273, -0.061)
    y = 3.0
    errors = []
    for k in range(10):
        u = rng.uniform(-2.0, 2.0)
        y_next = after.a * y + after.b * u + after.d
        eps, _ = est.update(y, u, y_next)
        errors.append(eps)
        y = y_next
        if k == 0:
            assert est.changes == 1  # the first sample of the new plant
    assert tuple(est.theta) == pytest.approx(tuple(after), rel=0.05)


def hold_speed(
    est: RecursiveLeastSquares, plant: DiscretePlant, n: int, rng: random.Random, x: float
) -> float:
    """n samples of a loop holding 5 rad/s with the estimates (certainty equivalence, the
    reference model's pole 0.9) on an encoder of noise 0.004 and quantum 0.01; the last
    true speed x (process noise 0.001)."""

    def measure(x: float) -> float:
        return round((x + rng.gauss(0.0, 0.004)) / 0.01) * 0.01

    y = measure(x)
    for _ in range(n):
        u = (0.9 * y + 0.1 * 5.0 - est.a * y - est.d) / est.b
        x = plant.a * x + plant.b * u + plant.d + rng.gauss(0.0, 0.001)
        y_next = measure(x)
        est.update(y, u, y_next)
        y = y_next
    return x


def test_a_load_step_at_constant_speed_moves_d_and_leaves_a_and_b() -> None:
    # at one operating point a load change and a change of a or b look alike; the load's
    # is the one taken (giving b the jump's spread there drove it to its bound, step by step)
    rng = random.Random(11)
    est = make()
    feed(est, TRUE, 300, rng)
    y = hold_speed(est, TRUE, 200, rng, 0.0)
    for step in range(1, 11):  # ten load steps of 0.05 rad/s per sample, 25 samples apart
        y = hold_speed(est, DiscretePlant(TRUE.a, TRUE.b, TRUE.d - 0.05 * step), 25, rng, y)
    assert est.changes >= 10
    assert est.b == pytest.approx(TRUE.b, rel=0.05)
    assert est.a == pytest.approx(TRUE.a, rel=0.02)  # the pole and the load trade a little
    loaded = DiscretePlant(TRUE.a, TRUE.b, TRUE.d - 0.5)
    u = (5.0 * (1.0 - loaded.a) - loaded.d) / loaded.b  # what holds 5 rad/s now
    predicted = est.a * 5.0 + est.b * u + est.d
    assert predicted == pytest.approx(5.0, abs=0.01)  # the operating point, d carrying the load
    assert y == pytest.approx(5.0, abs=0.05)


def test_one_outlier_is_undone_by_the_next_sample() -> None:
    rng = random.Random(12)
    est = make()
    feed(est, TRUE, 300, rng)
    before = est.theta
    y, u = 3.0, 0.4
    est.update(y, u, TRUE.a * y + TRUE.b * u + TRUE.d + 1.0)  # one frame 1 rad/s off
    assert est.changes == 1
    halfway = est.theta  # the law meets the jump halfway until the next sample decides
    assert 0.3 < (halfway.d - before.d) < 0.7
    y, u = 2.0, -0.5
    est.update(y, u, TRUE.a * y + TRUE.b * u + TRUE.d)
    assert tuple(est.theta) == pytest.approx(tuple(before), abs=1e-3)


def test_a_sensor_gone_bad_is_not_learnt_from() -> None:
    rng = random.Random(13)
    est = make()
    feed(est, TRUE, 300, rng)
    y = 3.0
    for _ in range(4):  # a burst of 1 rad/s noise: nothing explains it
        u = rng.uniform(-2.0, 2.0)
        est.update(y, u, TRUE.a * y + TRUE.b * u + TRUE.d + rng.choice((-1.0, 1.0)))
    assert tuple(est.theta) == pytest.approx(tuple(TRUE), rel=0.02)


def test_a_small_persistent_offset_is_detected_and_learnt() -> None:
    # at 2 ms a change of the plant shows as an error of about one noise level per sample,
    # never 10 sigma at once nor 3 sigma RMS; at the reference model's pole it adds up
    rng = random.Random(14)
    est = make()
    feed(est, TRUE, 300, rng)
    y = hold_speed(est, TRUE, 300, rng, 0.0)
    shifted = DiscretePlant(TRUE.a, TRUE.b, TRUE.d + 0.006)  # 1.5 noise sigma per sample
    y = hold_speed(est, shifted, 60, rng, y)
    assert est.changes >= 1
    assert est.d == pytest.approx(shifted.d, abs=0.002)


def test_no_false_alarm_on_noisy_data() -> None:
    est = make()
    rng = random.Random(5)
    y = 0.0
    for _ in range(20_000):
        u = rng.uniform(-2.0, 2.0)
        y_next = TRUE.a * y + TRUE.b * u + TRUE.d + rng.gauss(0.0, 0.004)
        est.update(y, u, y_next)
        y = y_next
    assert est.changes == 0
    assert tuple(est.theta) == pytest.approx(tuple(TRUE), rel=0.02)


def test_projection_puts_a_coordinate_on_its_bound_and_leaves_p_alone() -> None:
    # a plant just outside the box in a: the estimate ends on the face, inside the box
    outside = DiscretePlant(1.01, 0.3, 0.0)
    est = make()
    free = RecursiveLeastSquares(
        0.998, 0.015, ParameterBox(-9, 9, -9, 9, -9, 9), START, default_covariance(BOX)
    )
    rng = random.Random(6)
    y = 0.0
    for _ in range(40):
        u = rng.uniform(-2.0, 2.0)
        y_next = outside.a * y + outside.b * u + outside.d
        est.update(y, u, y_next)
        free.update(y, u, y_next)
        y = y_next
        assert BOX.contains(*est.theta)
    assert est.a == BOX.a_max  # pinned at its bound ...
    assert free.a == pytest.approx(1.01, abs=1e-4)  # where the data pull it without the box
    # ... and P is what the data made it, bound or not
    assert est.covariance == pytest.approx(free.covariance, rel=1e-9, abs=1e-12)


def test_reset_projects_and_restores_the_initial_covariance() -> None:
    est = make()
    p0 = est.covariance
    feed(est, TRUE, 30, random.Random(7))
    assert est.covariance != p0
    est.reset(DiscretePlant(2.0, 0.01, 0.0))
    assert est.theta == (BOX.a_max, BOX.b_min, 0.0)
    assert est.covariance == p0


def test_frozen_estimator_and_copies_are_independent() -> None:
    est = make()
    twin = est.copy()
    est.frozen = True
    feed(est, TRUE, 30, random.Random(8))
    assert est.theta == START
    feed(twin, TRUE, 30, random.Random(8))
    assert tuple(twin.theta) == pytest.approx(tuple(TRUE), abs=1e-3)


@settings(max_examples=100)
@given(
    samples=st.lists(
        st.tuples(
            st.floats(-1e4, 1e4) | st.just(math.nan),
            st.floats(-10, 10),
            st.floats(-1e4, 1e4) | st.just(math.inf),
        ),
        min_size=1,
        max_size=60,
    )
)
def test_estimates_stay_finite_in_the_box_and_p_positive_definite(
    samples: list[tuple[float, float, float]],
) -> None:
    est = make()
    for y, u, y_next in samples:
        est.update(y, u, y_next)
        assert BOX.contains(*est.theta)
        eigen = np.linalg.eigvalsh(covariance(est))
        assert eigen.min() > 0.0 and np.all(np.isfinite(eigen))


def test_a_start_covariance_keeps_a_known_estimate_at_rest_and_the_box_bounds_p() -> None:
    """At rest (the load's torque held) hardly more than b u + d is observed: an encoder
    quantum of error moves b far with the box's P, hardly with the P of a fitted estimate;
    the trace bound and a reset stay the box's."""
    box_p = default_covariance(BOX)
    spread = (1e-4, 1e-3, 1e-3)  # (spread / noise)^2: the fit's at the noise level
    start = tuple((s / 0.015) ** 2 for s in spread)
    for p0, most in ((None, math.inf), (start, 0.01)):
        est = RecursiveLeastSquares(0.998, 0.015, BOX, TRUE, box_p, p0)
        rng = random.Random(4)
        y = y_meas = 0.0
        for _ in range(50):  # a second at 20 ms: process noise, a 0.01 rad/s encoder
            u = -TRUE.d / TRUE.b - 2.0 * y_meas  # holding the load, as the loop does at rest
            y = TRUE.a * y + TRUE.b * u + TRUE.d + rng.gauss(0.0, 0.001)
            seen = round((y + rng.gauss(0.0, 0.004)) / 0.01) * 0.01
            est.update(y_meas, u, seen)
            y_meas = seen
        moved = abs(est.b - TRUE.b)
        if p0 is None:
            assert moved > 0.05  # the box's guess: the data at rest pull b away
        else:
            assert moved < most
            assert covariance(est).trace() <= est.trace_max
            assert est.trace_max == pytest.approx(sum(box_p))
            est.reset(TRUE)
            assert est.covariance == [box_p[0], 0.0, 0.0, box_p[1], 0.0, box_p[2]]
    with pytest.raises(ValueError, match="start covariance must be > 0"):
        RecursiveLeastSquares(0.998, 0.015, BOX, TRUE, box_p, (0.0, 1.0, 1.0))
