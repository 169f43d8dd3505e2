"""The simulator: the daemon's per-sample path and the emulated drive, in one process.

Both ends talk over python-can's ``virtual`` interface through the transport
adapter, exactly as ``drivectl run`` and ``drivectl emulate`` do; only the
clock differs: it jumps from sample to sample instead of sleeping.  Per
sample k: the drive publishes DriveFeedback(y_meas[k]) at t_k; the controller
answers with the command; the drive latches it and integrates to t_k+1.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from drivectl.build import make_profile
from drivectl.config import DriveConfig, Scenario
from drivectl.core.estimators import Estimator
from drivectl.core.loop import StepResult
from drivectl.emulator.drive import DriveEmulator
from drivectl.errors import ConfigError
from drivectl.service.controller import Controller
from drivectl.service.reference_source import ProfileReference
from drivectl.transport import Transport, unique_virtual_channel

COLUMNS = (
    "time_s",
    "reference",
    "velocity",
    "velocity_measured",
    "reference_model",
    "control",
    "applied_control",
    "a_hat",
    "b_hat",
    "d_hat",
    "a_true",
    "b_true",
    "d_true",
    "prediction_error",
    "saturated",
    "adapted",
    "state",
    "fault_code",
    "monitors",
    "excitation",
    "law_command",
)

Progress = Callable[[int, int], None]


@dataclass(frozen=True)
class SimResult:
    scenario: Scenario
    drive: DriveConfig
    seed: int
    columns: dict[str, np.ndarray]
    summary: dict[str, Any]
    latch: str
    rejected: dict[str, int]


def check_compatible(scenario: Scenario, drive: DriveConfig) -> None:
    if not math.isclose(scenario.sample_time_s, drive.sample_time_s, rel_tol=1e-9):
        raise ConfigError(
            drive.source,
            "sample_time",
            f"the scenario's sample_time {scenario.sample_time_s!r} ({scenario.source})",
            repr(drive.sample_time_s),
        )
    if scenario.initial_estimate is not None:
        box = drive.estimator.bounds
        if not box.contains(*scenario.initial_estimate):
            raise ConfigError(
                scenario.source,
                "initial_estimate",
                f"a value inside the bounds of the estimator in {drive.source}",
                repr(tuple(scenario.initial_estimate)),
            )


def with_scenario_estimate(scenario: Scenario, drive: DriveConfig) -> DriveConfig:
    """The drive config with the scenario's ``initial_estimate``, if it has one."""
    if scenario.initial_estimate is None:
        return drive
    estimator = dataclasses.replace(drive.estimator, initial=scenario.initial_estimate)
    return dataclasses.replace(drive, estimator=estimator)


def simulate(
    scenario: Scenario,
    drive: DriveConfig,
    seed: int | None = None,
    progress: Progress | None = None,
    latch: str | None = None,
    estimator: Estimator | None = None,
) -> SimResult:
    """``estimator``: instead of the drive config's (the oracle of tools/compare_estimators.py)."""
    check_compatible(scenario, drive)
    drive = with_scenario_estimate(scenario, drive)
    seed = scenario.seed if seed is None else seed
    n_samples = scenario.samples
    ts = scenario.sample_time_s
    ctl_profile = make_profile(drive.service.wire, drive.source)
    emu_profile = make_profile(drive.service.wire, drive.source)
    reference = ProfileReference(scenario.reference, ts, drive.control.input_delay_samples)
    controller = Controller(drive, ctl_profile, reference, estimator)
    emulator = DriveEmulator(scenario, emu_profile, latch=latch, start_enabled=True, seed=seed)
    channel = unique_virtual_channel()
    ctl_bus = Transport.virtual(channel, [ctl_profile.feedback_id, ctl_profile.setpoint_id])
    emu_bus = Transport.virtual(channel, [emu_profile.command_id])
    tick = max(1, n_samples // 100)
    rows: list[int] = []  # the controller's row for each sample k, or -1 (no frame reached it)
    # the supervisor's state and fault code after each sample k (frame or not: a feedback
    # timeout changes them in tick(), between frames)
    states: list[tuple[int, int]] = []
    n_rows = 0
    try:
        for k in range(n_samples + 1):
            t = k * ts
            feedback = emulator.feedback()
            if feedback is not None:
                emu_bus.send(*feedback)
            while (frame := ctl_bus.recv(0.0)) is not None:
                for can_id, data in controller.on_frame(frame.can_id, frame.data, t):
                    ctl_bus.send(can_id, data)
            for can_id, data in controller.tick(t):
                ctl_bus.send(can_id, data)
            rows.append(len(controller.samples) - 1 if len(controller.samples) > n_rows else -1)
            states.append((controller.safety.supervisor.state, controller.safety.fault_code))
            n_rows = len(controller.samples)
            while (frame := emu_bus.recv(0.0)) is not None:
                emulator.on_frame(frame.can_id, frame.data, t)
            if k == n_samples:
                break
            emulator.advance()
            if progress is not None and k % tick == 0:
                progress(k, n_samples)
    finally:
        ctl_bus.close()
        emu_bus.close()
    if progress is not None:
        progress(n_samples, n_samples)
    columns = _columns(controller, emulator, rows, states, n_samples, ts)
    summary = summarize(scenario, columns, seed)
    final = controller.loop.estimator.theta
    summary["final_estimate"] = {"a": final.a, "b": final.b, "d": final.d}
    summary["estimator"] = drive.estimator.kind
    summary["input_delay_samples"] = drive.control.input_delay_samples
    summary["latch"] = emulator.latch
    rejected = dict(ctl_profile.rejected())
    return SimResult(scenario, drive, seed, columns, summary, emulator.latch, rejected)


def _columns(
    controller: Controller,
    emulator: DriveEmulator,
    rows: list[int],
    states: list[tuple[int, int]],
    n_samples: int,
    ts: float,
) -> dict[str, np.ndarray]:
    """One row per sample k; the controller's columns are NaN where no frame reached it,
    but for ``state`` and ``fault_code``, which are the supervisor's after that sample."""
    samples = controller.samples
    nan_result = StepResult._make([math.nan] * len(StepResult._fields))
    per_k = [samples[i] if i >= 0 else None for i in rows]
    results = [s.result if s is not None else nan_result for s in per_k]
    fields = [np.array(column, dtype=float) for column in zip(*results, strict=True)]
    result = dict(zip(StepResult._fields, fields, strict=True))

    def from_samples(name: str) -> np.ndarray:
        return np.array([getattr(s, name) if s is not None else math.nan for s in per_k], float)

    truth = emulator.truth
    velocity = [row.velocity for row in truth] + [emulator.y]
    applied = [row.applied_torque for row in truth] + [emulator.applied_now()]
    plants = np.array([row.plant for row in truth] + [emulator.schedule.at(n_samples * ts)])
    reference = np.array(controller.reference_values(n_samples + 1))
    return {
        "time_s": np.arange(n_samples + 1) * ts,
        "reference": reference,
        "velocity": np.array(velocity),
        "velocity_measured": np.array([row.velocity_measured for row in truth] + [emulator.y_meas]),
        "reference_model": result["reference_model"],
        "control": from_samples("command"),
        "applied_control": np.array(applied),
        "a_hat": result["a_hat"],
        "b_hat": result["b_hat"],
        "d_hat": result["d_hat"],
        "a_true": plants[:, 0],
        "b_true": plants[:, 1],
        "d_true": plants[:, 2],
        "prediction_error": result["prediction_error"],
        "saturated": result["saturated"],
        "adapted": result["adapted"],
        "state": np.array([s for s, _ in states], dtype=float),
        "fault_code": np.array([c for _, c in states], dtype=float),
        "monitors": from_samples("monitors"),
        "excitation": from_samples("excitation"),
        "law_command": result["command"],
    }


def summarize(scenario: Scenario, columns: dict[str, np.ndarray], seed: int) -> dict[str, Any]:
    """Figures of one run: tracking over t_k >= settle_time (to sample N inclusive)."""
    t = columns["time_s"]
    window = t >= scenario.settle_time_s - 1e-9
    error = (columns["velocity"] - columns["reference_model"])[window]
    error = error[np.isfinite(error)]  # samples whose frame never reached the controller
    eps = columns["prediction_error"][window]
    eps = eps[np.isfinite(eps)]
    n = scenario.samples
    return {
        "scenario": scenario.name,
        "seed": seed,
        "samples": n,
        "rms_tracking_error": float(np.sqrt(np.mean(error**2))) if error.size else math.nan,
        "max_abs_tracking_error": float(np.max(np.abs(error))) if error.size else math.nan,
        "rms_prediction_error": float(np.sqrt(np.mean(eps**2))) if eps.size else math.nan,
        "saturated_samples": int(np.nansum(columns["saturated"][:n])),
        "adapted_samples": int(np.nansum(columns["adapted"][: n + 1])),
        "final_true": {
            "a": float(columns["a_true"][-1]),
            "b": float(columns["b_true"][-1]),
            "d": float(columns["d_true"][-1]),
        },
    }
