"""The estimator issues' targets (6 and 11), checked on the simulator (seeded: deterministic).

The figures come from tools/compare_estimators.py (the README's table); each assertion
here keeps a margin below its target (20 %, 10 % for the delayed lesson at 0.0245, 5 % for
the worst ratio at 0.974).
"""

from __future__ import annotations

import statistics
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))

import compare_estimators as compare  # noqa: E402

SCENARIOS = ROOT / "config/scenarios"
pytestmark = pytest.mark.figures  # (the estimators' table: long simulations)


@pytest.fixture(scope="module")
def table() -> list[dict[str, object]]:
    return [compare.compare(p) for p in sorted(SCENARIOS.glob("*.yaml"))]


def row(table: list[dict[str, object]], name: str) -> dict[str, object]:
    return next(r for r in table if r["scenario"] == name)


def test_lesson_with_rls_within_0_020(table: list[dict[str, object]]) -> None:
    assert float(row(table, "lesson")["rls"]) <= 0.8 * 0.020  # type: ignore[arg-type]


def test_lesson_with_one_sample_of_delay_within_0_030(table: list[dict[str, object]]) -> None:
    assert float(row(table, "lesson-delay1")["rls"]) <= 0.9 * 0.030  # type: ignore[arg-type]


def test_rls_never_more_than_5_percent_worse_than_normalized_gradient(
    table: list[dict[str, object]],
) -> None:
    for r in table:
        assert float(r["rls/ng"]) <= 0.95 * 1.05, r["scenario"]  # type: ignore[arg-type]


def test_library_medians(table: list[dict[str, object]]) -> None:
    assert len(table) >= 12
    to_ng = statistics.median(float(r["rls/ng"]) for r in table)  # type: ignore[arg-type]
    to_oracle = statistics.median(float(r["rls/oracle"]) for r in table)  # type: ignore[arg-type]
    assert to_ng <= 0.8 * 0.35
    assert to_oracle <= 0.8 * 5.0


def test_parameters_within_5_percent_where_the_reference_excites(
    table: list[dict[str, object]],
) -> None:
    exciting = [r for r in table if r["pe"]]
    assert len(exciting) >= 8
    for r in exciting:
        assert float(r["param_rls"]) < 0.05, r["scenario"]  # type: ignore[arg-type]


def test_no_shipped_scenario_trips_the_bound_contact_monitor(
    table: list[dict[str, object]],
) -> None:
    for r in table:  # every motor lies inside its box: a trip would be false
        assert r["bound_trips"] == 0, r["scenario"]


# Issue 11: the loop at fast sampling (rls on block means; README, "Fast sampling")
FAST_MS = (1.0, 2.0, 5.0)


@pytest.mark.parametrize("sample_time_ms", FAST_MS)
def test_the_lesson_within_4_times_the_oracle_at_fast_sample_times(sample_time_ms: float) -> None:
    r = compare.compare(SCENARIOS / "lesson.yaml", sample_time_ms / 1000.0)
    assert float(r["rls/oracle"]) <= 0.8 * 4.0  # type: ignore[arg-type]
    assert r["bound_trips"] == 0


def test_the_fast_scenarios_within_4_times_the_oracle(table: list[dict[str, object]]) -> None:
    fast = [
        r
        for p, r in zip(sorted(SCENARIOS.glob("*.yaml")), table, strict=True)
        if round(compare.load_scenario(p).sample_time_s * 1000.0, 6) in FAST_MS
    ]
    assert {"lesson-1ms", "joint-1ms", "lesson-2ms", "light-fast", "lesson-5ms"} <= {
        str(r["scenario"]) for r in fast
    }
    for r in fast:
        assert float(r["rls/oracle"]) <= 0.8 * 4.0, r["scenario"]  # type: ignore[arg-type]
