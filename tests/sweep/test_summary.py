"""What the summary says of a table (drivectl/sweep/summary.py), on rows made by hand."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from drivectl.sweep.execute import lost
from drivectl.sweep.spec import load_spec
from drivectl.sweep.summary import explaining, spearman, summarize, summary_lines


def rows_for(spec_path: Path) -> tuple[Any, list[dict[str, Any]]]:
    """The plan's rows with a merit made from the drawn inertia (and nothing else), a
    stop on every fourth run of variant 0 and one failed run of variant 1."""
    spec = load_spec(spec_path)
    tasks = spec.tasks()
    rows = lost(tasks, "")
    for row in rows:
        row.update(
            status="ok",
            rms_tracking_error=0.01 + row["inertia"] ** 4 * (1 + row["variant"]),
            worst_state="SAFE_STOP" if row["variant"] == 0 and row["draw"] % 4 == 0 else "ADAPTIVE",
        )
    rows[-1].update(status="failed", error="RuntimeError: boom", rms_tracking_error=math.nan)
    return spec, rows


def test_counts_spreads_and_the_worst_runs(small_spec: Path) -> None:
    spec, rows = rows_for(small_spec)
    summary = summarize(spec, rows)
    v0, v1 = summary.variants
    assert (summary.planned, summary.recorded) == (8, 8)
    assert (v0.runs, v0.failed, v0.stopped, v0.fell_back) == (4, 0, 1, 1)
    assert (v1.runs, v1.failed, v1.stopped) == (4, 1, 0)
    merits0 = sorted((r["rms_tracking_error"] for r in rows if r["variant"] == 0), reverse=True)
    assert [w.merit for w in v0.worst] == merits0[:2]
    assert v0.spreads["rms_tracking_error"].maximum == merits0[0]
    assert v0.spreads["rms_tracking_error"].quantiles[1] == float(np.median(merits0))
    assert v1.spreads["rms_tracking_error"].count == 3
    assert v1.errors == ((rows[-1]["run_id"], "RuntimeError: boom"),)
    assert v0.worst[0].drawn["config.estimator.kind"] == "rls"
    text = "\n".join(summary_lines(summary, {v0.worst[0].run_id: "drivectl sim x.yaml"}))
    assert "25.0 % were stopped" in text and "drivectl sim x.yaml" in text
    assert "failed v1-s0-d3: RuntimeError: boom" in text


def test_the_parameter_that_makes_the_merit_explains_it_most(small_spec: Path) -> None:
    spec, rows = rows_for(small_spec)
    ranked = explaining(spec, rows)
    assert ranked[0][0] == "inertia" and math.isclose(ranked[0][1], 1.0)
    assert [name for name, _ in ranked][1:] in (["load", "quantum"], ["quantum", "load"])


def test_spearman_by_hand() -> None:
    assert spearman(np.array([1.0, 2.0, 3.0]), np.array([10.0, 30.0, 20.0])) == 0.5
    # ties share their mean rank: ranks (0.5, 0.5, 2) against (0, 1, 2)
    assert math.isclose(spearman(np.array([1.0, 1.0, 2.0]), np.array([1.0, 2.0, 3.0])), 0.75**0.5)
    assert math.isnan(spearman(np.array([1.0, 1.0]), np.array([1.0, 2.0])))
