from __future__ import annotations

import math

import pytest

from drivectl.core.reference import Constant, Ramp, ReferenceProfile, Segment, Sine, Sines

PROFILE = ReferenceProfile(
    (
        Segment(2.0, Constant(0.0)),
        Segment(8.0, Ramp(0.0, 6.0)),
        Segment(26.0, Sines(7.0, (Sine(2.0, 0.40),))),
    )
)


def test_segments_cover_t_below_until() -> None:
    assert PROFILE.value_at(0.0) == 0.0
    assert PROFILE.value_at(2.0 - 2e-9) == 0.0
    assert PROFILE.value_at(2.0 - 5e-10) == 0.0  # within 1e-9 of until: the next segment
    assert PROFILE.value_at(5.0) == pytest.approx(3.0)
    assert PROFILE.value_at(8.0) == pytest.approx(7.0)


def test_sine_time_is_measured_from_the_segment_start() -> None:
    t = 8.0 + 0.625  # a quarter period of 0.4 Hz
    assert PROFILE.value_at(t) == pytest.approx(9.0)


def test_after_the_last_until_the_profile_holds() -> None:
    end = 7.0 + 2.0 * math.sin(2 * math.pi * 0.4 * 18.0)
    assert PROFILE.value_at(26.0) == pytest.approx(end)
    assert PROFILE.value_at(100.0) == pytest.approx(end)


def test_segments_must_advance() -> None:
    with pytest.raises(ValueError):
        ReferenceProfile((Segment(2.0, Constant(0.0)), Segment(2.0, Constant(1.0))))


def test_sample_equals_value_at_everywhere() -> None:
    ts = 0.02
    values = PROFILE.sample(ts, 2000)
    assert values == [PROFILE.value_at(k * ts) for k in range(2000)]
