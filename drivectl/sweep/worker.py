"""One batch of a sweep's runs, in the worker's process: each run is ``drivectl sim``'s
simulation (``simulate_axes``, called here, no process per run), its row the figures of
the table.  A run that raises is a row with status ``failed`` and its error, not the end
of the batch."""

from __future__ import annotations

import math
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from drivectl.config import DriveConfig, Scenario, config_from, scenarios_from
from drivectl.config.schema import Node
from drivectl.core.supervisor import State
from drivectl.sweep.spec import RunTask

Row = dict[str, Any]

# the figures of a run, after its parameters (README, "Sweeping a fleet")
FIGURES = (
    "rms_tracking_error",
    "max_abs_tracking_error",
    "rms_prediction_error",
    "saturated_samples",
    "worst_state",
    "first_stop_s",
    "a_hat_error",
    "b_hat_error",
    "d_hat_error",
)


def build(task: RunTask) -> tuple[Scenario, DriveConfig]:
    """The run's scenario and drive config, through the loaders of ``drivectl sim``."""
    from drivectl.sim import check_compatible, pair_axes

    config, scenario = task.documents()
    where = f"{task.run_id} of the sweep"
    machine = config_from(
        Node(f"{task.variant.config_path} ({where})", "", config),
        Path(task.variant.config_path).parent,
    )
    scenarios = scenarios_from(Node(f"{task.template.path} ({where})", "", scenario))
    ((played, drive),) = pair_axes(scenarios, machine)
    check_compatible(played, drive)
    return played, drive


def run_task(task: RunTask) -> Row:
    from drivectl.sim import simulate

    try:
        scenario, drive = build(task)
        summary = simulate(scenario, drive, keep="plot").summary
    except Exception as exc:  # (any: the row says what, the sweep goes on)
        last = traceback.extract_tb(exc.__traceback__)[-1:]
        at = f" at {Path(last[0].filename).name}:{last[0].lineno}" if last else ""
        return failed_row(task, f"{type(exc).__name__}: {exc}{at}")
    row = identity(task)
    est, true = summary["final_estimate"], summary["final_true"]
    row.update(
        rms_tracking_error=summary["rms_tracking_error"],
        max_abs_tracking_error=summary["max_abs_tracking_error"],
        rms_prediction_error=summary["rms_prediction_error"],
        saturated_samples=float(summary["saturated_samples"]),
        worst_state=State(summary["worst_state"]).name,
        first_stop_s=math.nan if summary["first_stop_s"] is None else summary["first_stop_s"],
        a_hat_error=est["a"] - true["a"],
        b_hat_error=est["b"] - true["b"],
        d_hat_error=est["d"] - true["d"],
        status="ok",
        error="",
    )
    return row


def failed_row(task: RunTask, error: str) -> Row:
    """The row of a run that gave no figures: status ``failed`` and why."""
    row = identity(task)
    row.update({name: math.nan for name in FIGURES})
    row.update(worst_state="", status="failed", error=error)
    return row


def identity(task: RunTask) -> Row:
    """The columns that say which run a row is: id, config, grid, template, draw, seed, the
    drawn values."""
    row: Row = {
        "run_id": task.run_id,
        "variant": task.variant.index,
        "config": Path(task.variant.config_path).name,
        "scenario": Path(task.template.path).name,
        "draw": task.draw,
        "seed": task.seed,
    }
    for key, value in task.variant.grid:
        row[key] = str(value)
    for change, value in zip(task.changes, task.values, strict=True):
        row[change.column] = value
    return row


@dataclass(frozen=True)
class Batch:
    rows: list[Row]
    busy_s: float  # the worker's time on these runs (what the scheduling is measured by)


def run_batch(tasks: list[RunTask]) -> Batch:
    start = time.perf_counter()
    rows = [run_task(task) for task in tasks]
    return Batch(rows, time.perf_counter() - start)
