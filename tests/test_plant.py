from __future__ import annotations

import pytest

from drivectl.plant import MotorSegment, PlantSchedule, quantize


def test_quantize_rounds_half_to_even() -> None:
    assert quantize(0.5, 1.0) == 0.0
    assert quantize(1.5, 1.0) == 2.0
    assert quantize(-2.5, 1.0) == -2.0
    assert quantize(0.123, 0.01) == pytest.approx(0.12)
    assert quantize(0.123, 0.0) == 0.123


def test_schedule_switches_at_the_segment_start_within_1e_9() -> None:
    segments = [
        MotorSegment(0.0, 0.02, 0.08, 0.5, 0.04),
        MotorSegment(0.3, 0.04, 0.08, 0.5, 0.04),
    ]
    sched = PlantSchedule(segments, 0.1)
    assert sched.at(0.2) == sched.plants[0]
    assert sched.at(0.1 + 0.2) == sched.plants[1]  # 0.30000000000000004
    assert sched.at(0.3 - 5e-10) == sched.plants[1]
    assert sched.index_at_samples(5, 0.1).tolist() == [0, 0, 0, 1, 1]


def test_first_segment_must_start_at_zero() -> None:
    with pytest.raises(ValueError, match="must start at 0"):
        PlantSchedule([MotorSegment(1.0, 0.02, 0.08, 0.5, 0.04)], 0.02)
