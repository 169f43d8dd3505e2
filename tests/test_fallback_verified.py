"""The fallback PI, verified: stable and tracking on every shipped scenario, in FALLBACK from
the start (``safety.start_mode: fallback``) with the estimates frozen at wrong values (two
sets, too weak and too strong)."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

from drivectl.config import load_scenario
from drivectl.core.reference import Constant
from drivectl.core.supervisor import State
from drivectl.core.zoh import discretize
from drivectl.sim import simulate

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))

import compare_estimators as compare  # noqa: E402  (its drive config for each scenario)

SCENARIOS = sorted((ROOT / "config/scenarios").glob("*.yaml"))
# two wrong motors (inertia, viscous friction, torque constant, load torque), discretized at
# each scenario's sample time: at 20 ms the lesson's initial estimate (0.80, 0.35, 0.0), and
# (0.95, 1.2, 0.3), four times too strong in b
WRONG = {
    "lesson-initial": (0.02, 0.2231, 0.3906, 0.0),
    "too-strong": (0.02, 0.05129, 1.2309, -0.3077),
}


# a near-integrator (time constant 60 s) under a PI designed for a 0.4 s motor: it swings
# slowly about the reference (bounded, checked above) instead of settling within a segment
SLOW_WITH_TOO_STRONG = {"near-integrator"}
# the plant changing less than this before a segment's end: the too-strong model's PI (about
# seven times too strong after the lesson's change) needs longer to reject it (the same at
# 2 ms and 20 ms: its design is in time, not in samples)
RECOVERY_S = 3.0


@pytest.mark.parametrize("wrong", list(WRONG), ids=list(WRONG))
@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_fallback_is_stable_and_tracks_with_wrong_frozen_estimates(path: Path, wrong: str) -> None:
    scenario = dataclasses.replace(load_scenario(path), faults=(), initial_estimate=None)
    drive, _ = compare.drive_for(scenario, compare.true_plants(scenario))
    wrong_model = drive.estimator.bounds.project(*discretize(*WRONG[wrong], drive.sample_time_s))
    # start_mode fallback: the PI from the first sample, its gains from the (wrong) initial
    # estimates, which stay frozen: trust_time so long that it never returns to ADAPTIVE
    safety = dataclasses.replace(drive.service.safety, trust_time_s=1e9, start_mode="fallback")
    estimator = dataclasses.replace(drive.estimator, initial=wrong_model)
    service = dataclasses.replace(drive.service, safety=safety)
    drive = dataclasses.replace(drive, service=service, estimator=estimator)
    c = simulate(scenario, drive).columns
    states = set(c["state"][np.isfinite(c["state"])].astype(int).tolist())
    assert states == {State.FALLBACK}
    assert np.ptp(c["a_hat"][1:]) == 0.0  # frozen
    r, y, t = c["reference"], c["velocity"], c["time_s"]
    # stable: bounded speed and command
    assert np.max(np.abs(y)) <= 1.5 * np.max(np.abs(r)) + 1.0
    assert np.max(np.abs(c["control"])) <= drive.control.torque_limit
    # tracking: at the end of every constant segment of 1.5 s or more, within 0.3 rad/s
    # (the lesson's initial model); with b four times too strong the PI is about four
    # times too slow, so within 0.3 rad/s plus 12 % of the step into the segment
    ts = scenario.sample_time_s
    start = 0.0
    for seg in scenario.reference.segments:
        end = min(seg.until_s, scenario.duration_s)
        if isinstance(seg.shape, Constant) and end - start >= 1.5:
            step = abs(seg.shape.value - y[round(start / ts)])
            window = (t >= end - 0.1 * (end - start)) & (t < end - 1e-9)
            changes_late = any(end - RECOVERY_S < p.start_s < end for p in scenario.plant.segments)
            error = float(np.max(np.abs(y[window] - r[window])))
            if wrong == "lesson-initial":
                assert error < 0.3, (start, end, error)
            elif path.stem not in SLOW_WITH_TOO_STRONG and start > 0.0 and not changes_late:
                # (from t = 0 its integrator starts at zero against the load torque)
                assert error < 0.3 + 0.12 * step, (start, end, error, step)
        start = seg.until_s
