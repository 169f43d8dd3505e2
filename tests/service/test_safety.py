"""The supervisor's recovery from a wrong model: learning in FALLBACK, the bumpless return."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from drivectl.config import DriveConfig, load_drive_config, load_scenario, with_kind
from drivectl.core.supervisor import State
from drivectl.sim import SimResult, simulate

ROOT = Path(__file__).resolve().parents[2]
WRONG = load_scenario(ROOT / "config/scenarios/wrong-initial.yaml")


def run(fallback_learning: bool, kind: str = "normalized_gradient") -> SimResult:
    """The wrong start with the lesson's law: it learns slowly enough for the residual
    monitor to trip (rls does not let it: see the last test of this group)."""
    drive = load_drive_config(ROOT / "config/drive.yaml")
    safety = dataclasses.replace(drive.service.safety, fallback_learning=fallback_learning)
    service = dataclasses.replace(drive.service, safety=safety)
    estimator = with_kind(drive.estimator, kind)
    return simulate(WRONG, dataclasses.replace(drive, service=service, estimator=estimator))


def changes(states: np.ndarray) -> list[int]:
    out = [int(states[0])]
    for s in states[1:]:
        if int(s) != out[-1]:
            out.append(int(s))
    return out


def test_a_wrong_start_falls_back_learns_and_returns_to_adaptive() -> None:
    c = run(True).columns
    assert changes(c["state"]) == [State.ADAPTIVE, State.FALLBACK, State.ADAPTIVE]
    back = int(np.flatnonzero(c["state"] == State.FALLBACK)[-1]) + 1
    assert c["time_s"][back] < 8.0  # learnt from the PI's first step already
    # the estimates it returned with are near the truth of that time (b within 35 %)
    assert abs(c["b_hat"][back + 1] - c["b_true"][back]) < 0.35 * c["b_true"][back]
    # and it tracks from there on as well as the PI did (no jump at the switch)
    err = np.abs(c["velocity"] - c["reference_model"])
    assert np.max(err[back : back + 50]) < 0.5


def test_the_return_sample_sends_the_pi_command_not_the_stale_law() -> None:
    c = run(True).columns
    back = int(np.flatnonzero(c["state"] == State.FALLBACK)[-1]) + 1
    # the law's candidate of that sample was computed with the wrong frozen estimates
    assert abs(c["law_command"][back] - c["control"][back]) > 1.0
    assert abs(c["control"][back] - c["control"][back - 1]) < 0.1


def test_without_learning_the_wrong_model_keeps_it_in_fallback() -> None:
    c = run(False).columns
    assert changes(c["state"]) == [State.ADAPTIVE, State.FALLBACK]
    # the fallback still tracks: every constant segment of 4 s ends within 0.3 rad/s
    t, y, r = c["time_s"], c["velocity"], c["reference"]
    for end in (8.0, 14.0, 20.0):
        window = (t >= end - 0.5) & (t < end - 1e-9)
        assert np.max(np.abs(y[window] - r[window])) < 0.3, end


def test_rls_learns_the_wrong_start_away_before_the_residual_monitor_trips() -> None:
    c = run(True, kind="rls").columns
    assert changes(c["state"]) == [State.ADAPTIVE]
    eps = np.nan_to_num(c["prediction_error"])
    window = 25  # the residual monitor's 0.5 s at 20 ms
    rms = np.sqrt(np.convolve(eps**2, np.ones(window) / window, mode="valid"))
    assert float(np.max(rms)) < 0.5  # the threshold: its first samples' errors come close
    assert float(np.max(rms[50:])) < 0.05  # and a second later the model is right


def test_learning_in_fallback_changes_nothing_when_the_model_was_right() -> None:
    # the sensor-failure scenario returns with the frozen (trusted) estimates either way
    scenario = load_scenario(ROOT / "config/scenarios/sensor-failure.yaml")
    drive: DriveConfig = load_drive_config(ROOT / "config/drive.yaml")
    with_learning = simulate(scenario, drive).columns
    safety = dataclasses.replace(drive.service.safety, fallback_learning=False)
    service = dataclasses.replace(drive.service, safety=safety)
    without = simulate(scenario, dataclasses.replace(drive, service=service)).columns
    assert changes(with_learning["state"]) == changes(without["state"])


def test_estimates_pinned_at_the_box_never_become_the_trusted_model() -> None:
    from drivectl.build import make_loop
    from drivectl.core.loop import StepResult
    from drivectl.service.safety import Safety

    drive = load_drive_config(ROOT / "config/drive.yaml")
    box = drive.estimator.bounds

    def run(a_hat: float) -> tuple[float, float, float]:
        loop = make_loop(drive)
        safety = Safety(drive, loop)
        safety.start()
        res = StepResult(0.5, 0.5, 0.5, 0.001, True, False, a_hat, 0.4, 0.0, 0.0)
        for _ in range(200):  # predicting perfectly, for longer than a residual window
            safety.shape_command(res, 1.0, 1.0)
        return safety.trusted

    assert run(0.9) == (0.9, 0.4, 0.0)
    assert run(box.a_max) == tuple(drive.estimator.initial)  # pinned: not trusted
