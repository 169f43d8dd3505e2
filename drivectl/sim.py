"""The scenario simulator: the core loop against the emulated motor, in simulated time.

Timing is the lesson's: u[k] is computed from y_meas[k]; the plant applies
v[k] = u[k - plant.input_delay_samples] over [t_k, t_k+1).  Noise is drawn
from ``default_rng(seed)`` in the order y_meas[0], then per sample the
process noise of y[k+1] and the measurement noise of y_meas[k+1].
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from drivectl.config import DriveConfig, Scenario
from drivectl.controller import make_loop
from drivectl.core.loop import StepResult
from drivectl.errors import ConfigError
from drivectl.plant import PlantSchedule, quantize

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
)

Progress = Callable[[int, int], None]


@dataclass(frozen=True)
class SimResult:
    scenario: Scenario
    drive: DriveConfig
    seed: int
    columns: dict[str, np.ndarray]
    summary: dict[str, Any]


def check_compatible(scenario: Scenario, drive: DriveConfig) -> None:
    if not math.isclose(scenario.sample_time_s, drive.sample_time_s, rel_tol=1e-9):
        raise ConfigError(
            drive.source,
            "sample_time",
            f"the scenario's sample_time {scenario.sample_time_s!r} ({scenario.source})",
            repr(drive.sample_time_s),
        )


def simulate(
    scenario: Scenario,
    drive: DriveConfig,
    seed: int | None = None,
    progress: Progress | None = None,
) -> SimResult:
    check_compatible(scenario, drive)
    seed = scenario.seed if seed is None else seed
    n_samples = scenario.samples
    ts = scenario.sample_time_s
    plant = scenario.plant
    n_plant = plant.input_delay_samples
    n_ctrl = drive.control.input_delay_samples
    schedule = PlantSchedule(plant.segments, ts)
    segment_index = schedule.index_at_samples(n_samples + 1, ts).tolist()
    plants = schedule.plants
    profile = scenario.reference
    reference = profile.sample(ts, n_samples + 1 + n_ctrl)
    # default_rng(seed).normal(0, s) one draw at a time equals s * standard_normal in sequence.
    z = np.random.default_rng(seed).standard_normal(2 * n_samples + 1).tolist()
    sigma_m = plant.measurement_noise_std
    sigma_p = plant.process_noise_std
    q = plant.encoder_quantum

    loop = make_loop(drive)
    step = loop.step
    y = 0.0
    y_meas = quantize(y + sigma_m * z[0], q)
    velocity = [y]
    measured = [y_meas]
    applied = []
    results = []
    pending = [0.0] * n_plant  # plant-side queue: u[k-n] .. u[k-1]
    plant_k = [plants[i] for i in segment_index]
    tick = max(1, n_samples // 100)
    for k in range(n_samples + 1):
        res = step(y_meas, reference[k], reference[k + n_ctrl])
        results.append(res)
        if n_plant:
            pending.append(res.command)
            v = pending.pop(0)
        else:
            v = res.command
        applied.append(v)
        if k == n_samples:
            break
        a, b, d = plant_k[k]
        y = a * y + b * v + d + sigma_p * z[2 * k + 1]
        y_meas = y + sigma_m * z[2 * k + 2]
        if q > 0.0:
            y_meas = q * round(y_meas / q)  # quantize(), inlined on the hot path
        velocity.append(y)
        measured.append(y_meas)
        if progress is not None and k % tick == 0:
            progress(k, n_samples)
    if progress is not None:
        progress(n_samples, n_samples)

    fields = [np.array(column, dtype=float) for column in zip(*results, strict=True)]
    result = dict(zip(StepResult._fields, fields, strict=True))
    truth = np.array(plant_k, dtype=float)
    columns = {
        "time_s": np.arange(n_samples + 1) * ts,
        "reference": np.array(reference[: n_samples + 1]),
        "velocity": np.array(velocity),
        "velocity_measured": np.array(measured),
        "reference_model": result["reference_model"],
        "control": result["command"],
        "applied_control": np.array(applied),
        "a_hat": result["a_hat"],
        "b_hat": result["b_hat"],
        "d_hat": result["d_hat"],
        "a_true": truth[:, 0],
        "b_true": truth[:, 1],
        "d_true": truth[:, 2],
        "prediction_error": result["prediction_error"],
        "saturated": result["saturated"],
        "adapted": result["adapted"],
    }
    final = loop.estimator.theta
    summary = summarize(scenario, columns, seed)
    summary["final_estimate"] = {"a": final.a, "b": final.b, "d": final.d}
    summary["estimator"] = drive.estimator.kind
    summary["input_delay_samples"] = n_ctrl
    return SimResult(scenario, drive, seed, columns, summary)


def summarize(scenario: Scenario, columns: dict[str, np.ndarray], seed: int) -> dict[str, Any]:
    """Figures of one run: tracking over t_k >= settle_time (to sample N inclusive)."""
    t = columns["time_s"]
    window = t >= scenario.settle_time_s - 1e-9
    error = (columns["velocity"] - columns["reference_model"])[window]
    eps = columns["prediction_error"][window]
    eps = eps[np.isfinite(eps)]
    n = scenario.samples
    return {
        "scenario": scenario.name,
        "seed": seed,
        "samples": n,
        "rms_tracking_error": float(np.sqrt(np.mean(error**2))),
        "max_abs_tracking_error": float(np.max(np.abs(error))),
        "rms_prediction_error": float(np.sqrt(np.mean(eps**2))) if eps.size else math.nan,
        "saturated_samples": int(np.sum(columns["saturated"][:n])),
        "adapted_samples": int(np.sum(columns["adapted"][: n + 1])),
        "final_true": {
            "a": float(columns["a_true"][-1]),
            "b": float(columns["b_true"][-1]),
            "d": float(columns["d_true"][-1]),
        },
    }
