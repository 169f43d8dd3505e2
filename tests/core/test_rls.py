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
    feed(est, TRUE, 2000, rng)  # and exact once forgetting has worn the prior away
    assert tuple(est.theta) == pytest.approx(tuple(TRUE), abs=1e-8)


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
