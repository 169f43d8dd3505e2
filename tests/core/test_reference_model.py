from __future__ import annotations

import math

import pytest

from drivectl.core.reference_model import ReferenceModel


def test_lesson_values() -> None:
    rm = ReferenceModel.from_time_constant(0.20, 0.02)
    assert rm.a_m == pytest.approx(math.exp(-0.1))
    assert rm.a_m == pytest.approx(0.904837, abs=5e-7)
    assert rm.b_m == pytest.approx(0.095163, abs=5e-7)
    assert rm.a_m + rm.b_m == pytest.approx(1.0)


def test_unit_dc_gain() -> None:
    rm = ReferenceModel.from_time_constant(0.05, 0.002)
    y = 0.0
    for _ in range(20_000):
        y = rm.next(y, 3.0)
    assert y == pytest.approx(3.0, rel=1e-12)


@pytest.mark.parametrize(("tau", "ts"), [(0.0, 0.02), (-1.0, 0.02), (0.2, 0.0)])
def test_rejects_non_positive_times(tau: float, ts: float) -> None:
    with pytest.raises(ValueError):
        ReferenceModel.from_time_constant(tau, ts)
