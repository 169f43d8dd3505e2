from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from drivectl.core.law import certainty_equivalent, friction_sign, predict, shape

any_float = st.floats(allow_nan=True, allow_infinity=True)


def test_lesson_problem_2_coefficients() -> None:
    a, b, d = 0.960789, 0.156842, -0.019605
    a_m, b_m = 0.90, 0.10

    def u(y: float, r: float) -> float:
        return certainty_equivalent(y, r, a, b, d, a_m, b_m, 0.05)

    offset = u(0.0, 0.0)
    assert offset == pytest.approx(0.12500, abs=5e-5)
    assert u(1.0, 0.0) - offset == pytest.approx(-0.38759, abs=5e-5)
    assert u(0.0, 1.0) - offset == pytest.approx(0.63758, abs=5e-5)
    # substituted into the plant it gives y[k+1] = 0.9 y[k] + 0.1 r[k]
    for y, r in [(1.0, 2.0), (-3.0, 5.0), (7.5, -1.0)]:
        assert a * y + b * u(y, r) + d == pytest.approx(a_m * y + b_m * r, abs=1e-12)


def test_divides_by_the_b_floor() -> None:
    assert certainty_equivalent(0.0, 1.0, 0.5, 0.001, 0.0, 0.9, 0.1, 0.05) == pytest.approx(2.0)


def test_predict_runs_the_model_over_pending_commands() -> None:
    assert predict(1.0, 0.5, 2.0, 0.1, []) == 1.0
    assert predict(1.0, 0.5, 2.0, 0.1, [3.0]) == pytest.approx(0.5 + 6.0 + 0.1)
    assert predict(1.0, 0.5, 2.0, 0.1, [3.0, -1.0]) == pytest.approx(0.5 * 6.6 - 2.0 + 0.1)


def test_predict_with_coulomb_friction_takes_it_out_at_each_predicted_speed() -> None:
    # 1.0 -> 0.5 + 2 (3 - 0.2) + 0.1 = 6.2; then at 6.2 the friction is against + again
    first = 0.5 * 1.0 + 2.0 * (3.0 - 0.2) + 0.1
    assert predict(1.0, 0.5, 2.0, 0.1, [3.0], 0.2, 0.05) == pytest.approx(first)
    second = 0.5 * first + 2.0 * (-4.0 - 0.2) + 0.1
    assert predict(1.0, 0.5, 2.0, 0.1, [3.0, -4.0], 0.2, 0.05) == pytest.approx(second)
    # within +-width of zero a share of it, none at standstill
    assert friction_sign(0.01, 0.05) == pytest.approx(0.2)
    assert friction_sign(0.0, 0.05) == 0.0 and friction_sign(-3.0) == -1.0


def test_shape_rate_limits_then_saturates() -> None:
    assert shape(10.0, 0.0, 5.0, math.inf) == 5.0
    assert shape(-10.0, 0.0, 5.0, math.inf) == -5.0
    assert shape(3.0, 0.0, 5.0, 1.0) == 1.0
    assert shape(-3.0, 0.5, 5.0, 1.0) == -0.5
    assert shape(float("nan"), 0.4, 5.0, 0.1) == pytest.approx(0.3)


@given(
    a=st.floats(0.0, 0.9995),
    b=st.floats(0.05, 1.5),
    d=st.floats(-1.5, 1.5),
    y=any_float,
    r=any_float,
    limit=st.floats(1e-3, 1e3),
    u_prev_share=st.floats(-1.0, 1.0),
    max_step=st.one_of(st.just(math.inf), st.floats(1e-6, 1e3)),
)
def test_command_is_finite_and_within_both_limits(
    a: float,
    b: float,
    d: float,
    y: float,
    r: float,
    limit: float,
    u_prev_share: float,
    max_step: float,
) -> None:
    u_prev = u_prev_share * limit
    u_ce = certainty_equivalent(y, r, a, b, d, 0.9, 0.1, 0.05)
    u = shape(u_ce, u_prev, limit, max_step)
    assert math.isfinite(u)
    assert -limit <= u <= limit
    assert abs(u - u_prev) <= max_step * (1 + 1e-12) + 1e-12
