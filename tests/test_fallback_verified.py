"""The fallback PI, verified: stable and tracking on every shipped scenario, in FALLBACK from
the start (``safety.start_mode: fallback``) with the estimates frozen at wrong values (two
sets, too weak and too strong)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from drivectl.config import load_drive_config, load_scenario
from drivectl.core.reference import Constant
from drivectl.core.supervisor import State
from drivectl.core.zoh import DiscretePlant
from drivectl.sim import simulate

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = sorted((ROOT / "config/scenarios").glob("*.yaml"))
WRONG = {
    "lesson-initial": DiscretePlant(0.80, 0.35, 0.0),
    "too-strong": DiscretePlant(0.95, 1.20, 0.30),
}


@pytest.mark.parametrize("wrong", list(WRONG), ids=list(WRONG))
@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_fallback_is_stable_and_tracks_with_wrong_frozen_estimates(path: Path, wrong: str) -> None:
    scenario = dataclasses.replace(load_scenario(path), faults=())
    config = "drive.yaml" if scenario.plant.input_delay_samples == 0 else "drive-delay1.yaml"
    drive = load_drive_config(ROOT / "config" / config)
    # start_mode fallback: the PI from the first sample, its gains from the (wrong) initial
    # estimates, which stay frozen: trust_time so long that it never returns to ADAPTIVE
    safety = dataclasses.replace(drive.service.safety, trust_time_s=1e9, start_mode="fallback")
    estimator = dataclasses.replace(drive.estimator, initial=WRONG[wrong])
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
    # tracking: at the end of every constant segment of 4 s or more, within 0.3 rad/s
    start = 0.0
    checked = 0
    for seg in scenario.reference.segments:
        end = min(seg.until_s, scenario.duration_s)
        if isinstance(seg.shape, Constant) and end - start >= 4.0:
            window = (t >= end - 0.5) & (t < end - 1e-9)
            assert np.max(np.abs(y[window] - r[window])) < 0.3, (start, end)
            checked += 1
        start = seg.until_s
    assert checked or "multisine" in path.stem
