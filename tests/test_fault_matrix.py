"""The fault matrix: every fault the emulator injects, in the sim with simulated time.

Each case: the fault from 5 s into the lesson scenario (12 s), what the
supervisor must end in, with which fault code, how fast, and the invariants
(the command finite and within its limit, every sample).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest

from drivectl.config import FaultSpec, load_drive_config, load_scenario
from drivectl.core.supervisor import State
from drivectl.service.safety import FaultCode
from drivectl.sim import SimResult, simulate

ROOT = Path(__file__).resolve().parents[1]
BASE = dataclasses.replace(load_scenario(ROOT / "config/scenarios/lesson.yaml"), duration_s=12.0)
DRIVE = load_drive_config(ROOT / "config/drive.yaml")
TS = 0.02
TIMEOUT = 3 * TS  # the default feedback_timeout


class Case(NamedTuple):
    fault: FaultSpec
    state: State  # where the supervisor is at the end of the run
    code: FaultCode
    zero_torque_within_s: float | None  # applied torque 0 this soon after the fault starts


MATRIX = {
    "stop_publishing": Case(
        FaultSpec("stop_publishing", 5.0, 1.0),
        State.SAFE_STOP,
        FaultCode.FEEDBACK_TIMEOUT,
        TIMEOUT + TS,
    ),
    "bus_silence": Case(
        FaultSpec("bus_silence", 5.0, 1.0),
        State.SAFE_STOP,
        FaultCode.FEEDBACK_TIMEOUT,
        TIMEOUT + TS,
    ),
    "drop_two_frames": Case(
        FaultSpec("drop_frames", 5.0, 2 * TS), State.ADAPTIVE, FaultCode.NONE, None
    ),
    "corrupt_crc_two": Case(
        FaultSpec("corrupt_crc", 5.0, 2 * TS), State.ADAPTIVE, FaultCode.NONE, None
    ),
    "corrupt_crc_flood": Case(
        FaultSpec("corrupt_crc", 5.0, 0.5), State.FAULT, FaultCode.INVALID_FRAMES, TIMEOUT + TS
    ),
    "replay_counter": Case(
        FaultSpec("replay_counter", 5.0, 0.5), State.FAULT, FaultCode.INVALID_FRAMES, TIMEOUT + TS
    ),
    "nan_payload": Case(
        FaultSpec("nan_payload", 5.0, 0.5), State.FAULT, FaultCode.INVALID_FRAMES, TIMEOUT + TS
    ),
    "velocity_spike": Case(
        FaultSpec("velocity_spike", 5.0, 0.0, magnitude=200.0), State.FAULT, FaultCode.OVERSPEED, TS
    ),
    "drive_fault": Case(FaultSpec("drive_fault", 5.0, 0.5), State.SAFE_STOP, FaultCode.DRIVE, TS),
    "noise_burst": Case(
        FaultSpec("noise_burst", 5.0, 1.0, magnitude=1.0), State.ADAPTIVE, FaultCode.NONE, None
    ),  # FALLBACK during the burst, then back
    "load_step": Case(
        FaultSpec("load_step", 5.0, 5.0, magnitude=0.3), State.ADAPTIVE, FaultCode.NONE, None
    ),
    "stuck_value": Case(FaultSpec("stuck_value", 5.0, 1.0), State.ADAPTIVE, FaultCode.NONE, None),
}

_cache: dict[str, SimResult] = {}


def run(name: str) -> SimResult:
    if name not in _cache:
        scenario = dataclasses.replace(BASE, faults=(MATRIX[name].fault,))
        _cache[name] = simulate(scenario, DRIVE)
    return _cache[name]


def first_zero_torque_after(result: SimResult, t0: float) -> float | None:
    c = result.columns
    for t, u in zip(c["time_s"], c["applied_control"], strict=True):
        if t >= t0 - 1e-9 and u == 0.0:
            return float(t)
    return None


@pytest.mark.parametrize("name", list(MATRIX))
def test_fault_reaction(name: str) -> None:
    case = MATRIX[name]
    c = run(name).columns
    # the state after every sample (between frames too: a feedback timeout acts in tick())
    assert State(int(c["state"][-1])) is case.state, name
    assert FaultCode(int(c["fault_code"][-1])) is case.code, name
    # the invariants: what was sent and what the drive applied is finite and within the limit
    processed = np.isfinite(c["reference_model"])  # the samples whose frame reached it
    sent = c["control"][processed]
    assert np.all(np.isfinite(sent)) and np.all(np.isfinite(c["applied_control"]))
    assert np.max(np.abs(sent)) <= DRIVE.control.torque_limit
    assert np.max(np.abs(c["applied_control"])) <= DRIVE.control.torque_limit + 1e-5
    zero_at = first_zero_torque_after(run(name), case.fault.start_s)
    if case.zero_torque_within_s is None:
        assert zero_at is None or zero_at > 9.0  # torque keeps flowing through the fault
    else:
        assert zero_at is not None
        assert zero_at - case.fault.start_s <= case.zero_torque_within_s + 1e-9, zero_at
        after = c["applied_control"][c["time_s"] >= zero_at - 1e-9]
        assert np.all(after == 0.0)  # and stays off: latched


def test_a_noise_burst_falls_back_and_returns() -> None:
    c = run("noise_burst").columns
    states = [int(s) for s in c["state"] if math.isfinite(s)]
    assert State.FALLBACK in states
    back = len(states) - 1 - states[::-1].index(State.FALLBACK)
    assert all(s == State.ADAPTIVE for s in states[back + 1 :])
    # in FALLBACK adaptation is frozen at the last trusted estimates: after the row that
    # switched (it still shows the estimate the law used there) they do not move
    rows = np.flatnonzero(c["state"] == State.FALLBACK)
    for key in ("a_hat", "b_hat", "d_hat"):
        assert np.ptp(c[key][rows[1:]]) == 0.0


def test_feedback_loss_is_the_controllers_own_stop_not_the_drive_watchdog() -> None:
    result = run("stop_publishing")
    zero_at = first_zero_torque_after(result, 5.0)
    row = next(r for r in result.columns["time_s"] if r >= (zero_at or 0))
    assert row == pytest.approx(5.0 + TIMEOUT, abs=1e-9)


def test_no_rejection_without_a_fault() -> None:
    assert simulate(BASE, DRIVE).rejected == {}


def matrix_rows() -> list[tuple[str, str, str, str]]:
    """(fault, reaction, bound, measured) for the README."""
    out = []
    for name, case in MATRIX.items():
        zero_at = first_zero_torque_after(run(name), case.fault.start_s)
        measured = (
            "torque kept"
            if case.zero_torque_within_s is None
            else (f"{(zero_at or math.nan) - case.fault.start_s:.3f} s")
        )
        bound = "-" if case.zero_torque_within_s is None else f"{case.zero_torque_within_s:.2f} s"
        out.append((name, f"{case.state.name}, {case.code.name}", bound, measured))
    return out
