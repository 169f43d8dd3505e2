from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from drivectl.core.zoh import DiscretePlant, PhysicalRanges, box_from_physical_ranges, discretize


def test_lesson_problem_1() -> None:
    p = discretize(0.025, 0.10, 0.40, 0.05, 0.01)
    assert p.a == pytest.approx(0.960789, abs=5e-7)
    assert p.b == pytest.approx(0.156842, abs=5e-7)
    assert p.d == pytest.approx(-0.019605, abs=5e-7)


def test_lesson_case_study_plants() -> None:
    before = discretize(0.020, 0.080, 0.500, 0.040, 0.02)
    after = discretize(0.032, 0.100, 0.450, 0.100, 0.02)
    assert before == pytest.approx((0.923116, 0.480523, -0.038442), abs=5e-6)
    assert after == pytest.approx((0.939413, 0.272641, -0.060587), abs=5e-6)


def test_matches_the_closed_form() -> None:
    j, b, kt, tl, ts = 0.03, 0.2, 0.7, 0.15, 0.005
    a = math.exp(-b * ts / j)
    assert discretize(j, b, kt, tl, ts) == pytest.approx((a, kt / b * (1 - a), -tl / b * (1 - a)))


@pytest.mark.parametrize("friction", [0.0, 1e-14, 1e-10])
def test_zero_friction_limit(friction: float) -> None:
    j, kt, tl, ts = 0.02, 0.5, 0.04, 0.02
    p = discretize(j, friction, kt, tl, ts)
    assert p.a == pytest.approx(1.0, abs=1e-9)
    assert p.b == pytest.approx(kt * ts / j, rel=1e-9)
    assert p.d == pytest.approx(-tl * ts / j, rel=1e-9)


def test_small_friction_is_continuous_with_the_limit() -> None:
    near = discretize(0.02, 1e-7, 0.5, 0.04, 0.02)
    limit = discretize(0.02, 0.0, 0.5, 0.04, 0.02)
    assert near == pytest.approx(limit, rel=1e-6)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ((0.0, 0.1, 0.5, 0.0, 0.02), "inertia must be > 0"),
        ((-1.0, 0.1, 0.5, 0.0, 0.02), "inertia must be > 0"),
        ((0.02, 0.1, 0.5, 0.0, 0.0), "sample time must be > 0"),
        ((0.02, 0.1, 0.5, 0.0, -0.01), "sample time must be > 0"),
        ((0.02, -0.1, 0.5, 0.0, 0.02), "viscous friction must be >= 0"),
    ],
)
def test_rejects_non_physical_input(args: tuple[float, ...], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        discretize(*args)


@pytest.mark.parametrize(
    "ranges",
    [
        ((0.01, 0.05), (0.02, 0.2), (0.2, 0.8), (-0.3, 0.3)),
        ((0.001, 0.004), (0.0, 0.01), (0.05, 0.1), (0.0, 0.05)),
        ((0.5, 2.0), (0.5, 3.0), (1.0, 4.0), (-2.0, -0.5)),
    ],
)
def test_box_from_ranges_contains_a_dense_grid(
    ranges: tuple[tuple[float, float], ...],
) -> None:
    ts = 0.01
    box = box_from_physical_ranges(*ranges, sample_time_s=ts)
    grids = [np.linspace(lo, hi, 9) for lo, hi in ranges]
    points = np.array([tuple(discretize(*p, sample_time_s=ts)) for p in itertools.product(*grids)])
    assert box.contains(*points.min(axis=0), tol=1e-15)
    assert box.contains(*points.max(axis=0), tol=1e-15)
    # and the box is tight: its faces are reached by the grid (which includes the corners)
    assert (box.a_min, box.b_min, box.d_min) == pytest.approx(tuple(points.min(axis=0)))
    assert (box.a_max, box.b_max, box.d_max) == pytest.approx(tuple(points.max(axis=0)))


@given(
    st.floats(0.001, 0.5),
    st.floats(0.0, 1.0),
    st.floats(0.05, 2.0),
    st.floats(-1.0, 1.0),
    st.floats(0.0005, 0.05),
    st.floats(0.0005, 0.05),
)
def test_resample_is_the_same_motor_at_another_sample_time(
    j: float, bf: float, kt: float, tl: float, t1: float, t2: float
) -> None:
    from drivectl.core.zoh import resample

    got = resample(discretize(j, bf, kt, tl, t1), t1, t2)
    want = discretize(j, bf, kt, tl, t2)
    assert got.a == pytest.approx(want.a, rel=1e-9)
    assert got.b == pytest.approx(want.b, rel=1e-6)
    assert got.d == pytest.approx(want.d, rel=1e-6, abs=1e-12)


def test_implied_motor_says_what_a_box_means_at_its_sample_time() -> None:
    from drivectl.core.zoh import PhysicalRanges, implied_motor

    ranges = PhysicalRanges((0.01, 0.05), (0.02, 0.2), (0.2, 0.8), (-0.3, 0.3))
    text = implied_motor(ranges.box(0.02), 0.02)
    # B/J from 0.02/0.05 = 0.4 to 0.2/0.01 = 20 1/s; Kt/J and load/J span at least the
    # ranges' own ratios (4 to 80, -30 to 30), wider where B/J and Kt/J mix at the corners
    assert text.startswith("B/J 0.4 to 20 1/s, Kt/J ")
    lo, hi = (float(x) for x in text.split("Kt/J ")[1].split(" rad/s^2")[0].split(" to "))
    assert lo <= 4.0 and hi >= 80.0


# drive.yaml's ranges
RANGES = PhysicalRanges((0.01, 0.1), (0.001, 0.4), (0.25, 1.2), (-0.5, 0.5))


@given(
    st.floats(0.0, 1.0),
    st.floats(0.0, 1.0),
    st.floats(0.0, 1.0),
    st.floats(0.0, 1.0),
    st.sampled_from([0.001, 0.01, 0.02]),
)
def test_every_motor_in_the_ranges_is_realized(
    fj: float, fb: float, fk: float, fl: float, ts: float
) -> None:
    def within(r: tuple[float, float], f: float) -> float:
        return r[0] + f * (r[1] - r[0])

    motor = (
        within(RANGES.inertia_kg_m2, fj),
        within(RANGES.viscous_friction_nm_s, fb),
        within(RANGES.torque_constant_nm, fk),
        within(RANGES.load_torque_nm, fl),
    )
    assert RANGES.realizes(discretize(*motor, ts), ts, margin=1e-9)


def test_a_corner_mixture_of_the_box_is_no_motor() -> None:
    ts = 0.02
    box = RANGES.box(ts)
    # what rls learnt under 5 % cogging at 20 ms: inside the box, but B/J 36.8 1/s with
    # Kt/J 150 rad/s^2 needs an inertia under 8 g m^2 for Kt <= 1.2 (the range starts at 10)
    learnt = DiscretePlant(0.4793, 2.1165, 0.9731)
    assert box.contains(*learnt)
    assert not RANGES.realizes(learnt, ts)
    # by hand: B/J = -ln(0.4793) / 0.02 = 36.77 1/s; b = Kt/J Ts (1 - a) / x, x = 0.7354,
    # so Kt/J = 2.1165 * 0.7354 / (0.02 * 0.5207) = 149.5: J <= 1.2 * 1.1 / 149.5 = 8.8 g m^2
    # against the inertia's 10 / 1.1 = 9.1 g m^2
    assert RANGES.realizes(learnt, ts, margin=0.2)  # (1.44 / 149.5 = 9.6 >= 10 / 1.2 = 8.3)
    assert not RANGES.realizes(DiscretePlant(1.0, 0.2, 0.0), ts)  # no friction: B/J 0
    assert not RANGES.realizes(DiscretePlant(0.9, -0.1, 0.0), ts)  # a torque the wrong way
