from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from drivectl.core.estimators import NormalizedGradient
from drivectl.core.zoh import DiscretePlant, ParameterBox

WIDE = ParameterBox(-1e6, 1e6, 1e-9, 1e6, -1e6, 1e6)
LESSON_BOX = ParameterBox(0.0, 0.9995, 0.05, 1.50, -1.50, 1.50)

coef = st.floats(-3.0, 3.0)
signal = st.floats(-50.0, 50.0)


def _sq_dist(p: DiscretePlant, q: DiscretePlant) -> float:
    return sum((x - y) ** 2 for x, y in zip(p, q, strict=True))


@given(
    a=coef,
    b=st.floats(0.01, 3.0),
    d=coef,
    a_hat=coef,
    b_hat=st.floats(0.01, 3.0),
    d_hat=coef,
    y=signal,
    u=signal,
    gamma=st.floats(0.01, 1.99),
    delta=st.floats(1e-3, 10.0),
)
def test_unprojected_step_lowers_v_by_the_lesson_bound(
    a: float,
    b: float,
    d: float,
    a_hat: float,
    b_hat: float,
    d_hat: float,
    y: float,
    u: float,
    gamma: float,
    delta: float,
) -> None:
    true = DiscretePlant(a, b, d)
    est = NormalizedGradient(gamma, delta, 0.0, WIDE, DiscretePlant(a_hat, b_hat, d_hat))
    before = est.theta
    y_next = a * y + b * u + d
    eps, adapted = est.update(y, u, y_next)
    m = delta + y * y + u * u + 1.0
    v0 = _sq_dist(true, before)
    v1 = _sq_dist(true, est.theta)
    bound = gamma * (2.0 - gamma) * eps * eps / m
    assert v1 <= v0 - bound + 1e-9 * (1.0 + v0)
    assert adapted == (eps != 0.0)


@given(
    a=st.floats(0.0, 0.9995),
    b=st.floats(0.05, 1.5),
    d=st.floats(-1.5, 1.5),
    za=st.floats(-10, 10),
    zb=st.floats(-10, 10),
    zd=st.floats(-10, 10),
)
def test_box_projection_is_nonexpansive_towards_a_point_in_the_box(
    a: float, b: float, d: float, za: float, zb: float, zd: float
) -> None:
    theta = DiscretePlant(a, b, d)
    z = DiscretePlant(za, zb, zd)
    projected = LESSON_BOX.project(*z)
    assert LESSON_BOX.contains(*projected)
    assert _sq_dist(theta, projected) <= _sq_dist(theta, z) + 1e-12


@given(
    y=signal,
    u=signal,
    y_next=st.one_of(st.floats(-1e3, 1e3), st.sampled_from([math.nan, math.inf, -math.inf])),
)
def test_estimate_stays_in_the_box_and_finite(y: float, u: float, y_next: float) -> None:
    est = NormalizedGradient(1.9, 1e-3, 0.0, LESSON_BOX, DiscretePlant(0.8, 0.35, 0.0))
    est.update(y, u, y_next)
    assert all(math.isfinite(x) for x in est.theta)
    assert LESSON_BOX.contains(*est.theta)


def test_dead_zone_holds_the_estimate() -> None:
    est = NormalizedGradient(0.55, 1.0, 0.015, LESSON_BOX, DiscretePlant(0.8, 0.35, 0.0))
    eps, adapted = est.update(1.0, 1.0, 0.8 + 0.35 + 0.0149)
    assert eps == pytest.approx(0.0149)
    assert not adapted
    assert est.theta == (0.8, 0.35, 0.0)
    eps, adapted = est.update(1.0, 1.0, 0.8 + 0.35 + 0.0151)
    assert adapted
    assert est.theta != (0.8, 0.35, 0.0)


def test_frozen_estimator_reports_error_but_does_not_move() -> None:
    est = NormalizedGradient(0.55, 1.0, 0.0, LESSON_BOX, DiscretePlant(0.8, 0.35, 0.0))
    est.frozen = True
    eps, adapted = est.update(1.0, 1.0, 5.0)
    assert eps == pytest.approx(5.0 - 1.15)
    assert not adapted
    assert est.theta == (0.8, 0.35, 0.0)


def test_converges_on_noise_free_exciting_data() -> None:
    true = DiscretePlant(0.92, 0.48, -0.04)
    est = NormalizedGradient(1.0, 1.0, 0.0, LESSON_BOX, DiscretePlant(0.5, 1.0, 0.5))
    y = 0.0
    for k in range(20_000):
        u = math.sin(0.05 * k) + 0.5 * math.sin(0.31 * k)
        y_next = true.a * y + true.b * u + true.d
        est.update(y, u, y_next)
        y = y_next
    assert est.theta == pytest.approx(tuple(true), abs=1e-6)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"gain": 0.0}, "gain must be in"),
        ({"gain": 2.0}, "gain must be in"),
        ({"normalization": 0.0}, "normalization must be > 0"),
        ({"dead_zone": -1.0}, "dead zone must be >= 0"),
        ({"initial": DiscretePlant(1.5, 0.3, 0.0)}, "outside the bounds"),
    ],
)
def test_rejects_bad_settings(kwargs: dict[str, object], message: str) -> None:
    args: dict[str, object] = {
        "gain": 0.55,
        "normalization": 1.0,
        "dead_zone": 0.0,
        "box": LESSON_BOX,
        "initial": DiscretePlant(0.8, 0.35, 0.0),
    }
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        NormalizedGradient(**args)  # type: ignore[arg-type]
