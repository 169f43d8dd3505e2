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
from pathlib import Path
from typing import Any

import numpy as np

from drivectl.build import make_emulator, make_link
from drivectl.config import DriveConfig, Scenario
from drivectl.core.estimators import Estimator
from drivectl.emulator.motor import Truth
from drivectl.errors import ConfigError
from drivectl.service.controller import Controller, Sample
from drivectl.service.reference_source import ProfileReference
from drivectl.sim_record import RunRecord
from drivectl.transport import Transport, unique_virtual_channel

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
    keep: str = "all",
    csv_path: Path | None = None,
    latency_s: float = 0.0,
) -> SimResult:
    """``estimator``: instead of the drive config's (the oracle of tools/compare_estimators.py).
    ``keep="plot"``: ``columns`` holds a bounded copy for the plots (the summary is over every
    sample either way); ``csv_path``: every row written there as it comes."""
    check_compatible(scenario, drive)
    drive = with_scenario_estimate(scenario, drive)
    seed = scenario.seed if seed is None else seed
    n_samples = scenario.samples
    ts = scenario.sample_time_s
    protocol, host = make_link(drive)
    reference = ProfileReference(scenario.reference, ts, drive.control.input_delay_samples)
    controller = Controller(drive, protocol, host, reference, estimator)
    emulator = make_emulator(scenario, drive, latch=latch, start_enabled=True, seed=seed)
    channel = unique_virtual_channel()
    ctl_bus = Transport.virtual(channel, list(controller.receive_ids))
    emu_bus = Transport.virtual(channel, list(emulator.receive_ids))
    record = RunRecord(scenario, keep, csv_path)
    tick = max(1, n_samples // 100)
    safety = controller.safety
    try:
        for k in range(n_samples + 1):
            t = k * ts
            for can_id, data in emulator.publish():
                emu_bus.send(can_id, data)
            sample: Sample | None = None  # the controller's, or none (no frame reached it)
            while (frame := ctl_bus.recv(0.0)) is not None:
                handled = controller.on_frame(frame.can_id, frame.data, t)
                if handled.sample is not None:
                    sample = handled.sample
                for can_id, data in handled.frames:
                    ctl_bus.send(can_id, data)
            for can_id, data in controller.tick(t).frames:
                ctl_bus.send(can_id, data)
            for request in controller.requests(t):
                ctl_bus.send_remote(*request)
            # the supervisor's state after sample k, frame or not (a feedback timeout
            # changes it in tick(), between frames)
            state, fault_code = safety.supervisor.state, safety.fault_code
            while (frame := emu_bus.recv(0.0)) is not None:
                emulator.on_frame(frame.can_id, frame.data, t + latency_s, frame.is_remote)
            truth = emulator.advance() if k < n_samples else emulator.now()
            r = reference.at(k, t)[0]
            record.add(k, _row(t, r, truth, sample, state, fault_code))
            if progress is not None and k % tick == 0:
                progress(k, n_samples)
    finally:
        ctl_bus.close()
        emu_bus.close()
        record.close()
    if progress is not None:
        progress(n_samples, n_samples)
    summary = record.summary(scenario, seed)
    final = controller.loop.estimator.theta
    summary["final_estimate"] = {"a": final.a, "b": final.b, "d": final.d}
    summary["estimator"] = drive.estimator.kind
    summary["input_delay_samples"] = drive.control.input_delay_samples
    summary["latch"] = emulator.latch
    rejected = dict(protocol.rejected() + host.rejected())
    columns = record.columns()
    return SimResult(scenario, drive, seed, columns, summary, emulator.latch, rejected)


_NO_SAMPLE = (math.nan,) * 11  # the controller's 11 columns of a row


def _row(
    t: float, reference: float, truth: Truth, sample: Sample | None, state: int, fault_code: int
) -> tuple[float, ...]:
    """Row k of ``COLUMNS``: the controller's columns nan where no frame reached it, but for
    state and fault code, the supervisor's after the sample."""
    plant = truth.plant
    if sample is None:
        c = _NO_SAMPLE
    else:
        res = sample.result
        c = (
            res.reference_model,
            sample.command,
            res.a_hat,
            res.b_hat,
            res.d_hat,
            res.prediction_error,
            float(res.saturated),
            float(res.adapted),
            float(sample.monitors),
            sample.excitation,
            res.command,
        )
    return (
        t,
        reference,
        truth.velocity,
        truth.velocity_measured,
        c[0],
        c[1],
        truth.applied_torque,
        c[2],
        c[3],
        c[4],
        plant.a,
        plant.b,
        plant.d,
        c[5],
        c[6],
        c[7],
        float(state),
        float(fault_code),
        c[8],
        c[9],
        c[10],
    )
