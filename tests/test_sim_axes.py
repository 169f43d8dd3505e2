"""Several axes in the simulator: one virtual bus, one clock, frames routed by id; each axis
tracks as it does alone, and the safety group stops its members together."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from drivectl.cli import _with_wire, main
from drivectl.config import (
    DriveConfig,
    FaultSpec,
    MachineConfig,
    Scenario,
    at_sample_time,
    load_config,
    load_drive_config,
    load_scenario,
    load_scenarios,
)
from drivectl.config.service import SafetyGroup, StopMode
from drivectl.core.supervisor import State
from drivectl.errors import ConfigError
from drivectl.service.safety import FaultCode
from drivectl.sim import SimResult, pair_axes, simulate, simulate_axes

ROOT = Path(__file__).resolve().parents[1]
DRIVE = load_drive_config(ROOT / "config/drive.yaml")
STOPPED = (State.STOPPING, State.SAFE_STOP, State.FAULT)


def axis(scenario: Scenario, name: str, node_id: int, **safety: object) -> DriveConfig:
    """config/drive.yaml at the scenario's sample time, on its own node, named."""
    drive = _with_wire(at_sample_time(DRIVE, scenario.sample_time_s), None, None, node_id)
    svc = drive.service
    svc = dataclasses.replace(
        svc,
        host=dataclasses.replace(svc.host, node_id=node_id),  # drivectl's ids of its node
        safety=dataclasses.replace(svc.safety, **safety),
    )
    return dataclasses.replace(drive, name=name, service=svc)


def short(name: str, duration_s: float = 6.0, **changes: object) -> Scenario:
    scenario = load_scenario(ROOT / f"config/scenarios/{name}.yaml")
    return dataclasses.replace(scenario, duration_s=duration_s, settle_time_s=1.0, **changes)


def test_four_axes_with_other_motors_and_sample_times_track_as_each_does_alone() -> None:
    scenarios = [short(n) for n in ("lesson", "heavy-load-ramp-10ms", "lesson-5ms", "light-fast")]
    assert len({s.sample_time_s for s in scenarios}) == 4  # 20, 10, 5 and 2 ms
    pairs = [(s, axis(s, f"a{i}", i + 1)) for i, s in enumerate(scenarios)]
    together = simulate_axes(pairs)
    for (scenario, drive), result in zip(pairs, together, strict=True):
        alone = simulate(scenario, drive)
        assert result.summary["axis"] == drive.name
        for column, values in alone.columns.items():
            assert np.array_equal(values, result.columns[column], equal_nan=True), column
        same = {k: v for k, v in result.summary.items() if k != "axis"}
        assert same == alone.summary
        assert result.rejected == alone.rejected == {}
        assert (result.columns["state"][-1], result.summary["rms_tracking_error"] < 0.1) == (
            State.ADAPTIVE,
            True,
        )


def first_stop_s(result: SimResult) -> float:
    c = result.columns
    stopped = np.isin(c["state"], [float(s) for s in STOPPED])
    return float(c["time_s"][np.flatnonzero(stopped)[0]]) if stopped.any() else np.inf


def group_run(y_group: SafetyGroup) -> tuple[SimResult, ...]:
    """x (20 ms) has a drive fault at 3 s; y (20 ms, ramp stop) in group ``y_group``; z (5 ms,
    torque_off) in the group."""
    fault = (FaultSpec("drive_fault", 3.0, 1.0),)
    x = short("lesson", faults=fault)
    y = short("lesson", seed=15)
    z = short("lesson-5ms")
    return simulate_axes(
        [
            (x, axis(x, "x", 1)),
            (y, axis(y, "y", 2, group=y_group)),
            (z, axis(z, "z", 3, stop_mode=StopMode.TORQUE_OFF)),
        ]
    )


def test_with_group_all_a_fault_of_one_axis_stops_every_axis_within_one_of_its_samples() -> None:
    x, y, z = group_run(SafetyGroup.ALL)
    t_x = first_stop_s(x)
    assert 3.0 <= t_x <= 3.0 + 0.02 and x.columns["fault_code"][-1] == FaultCode.DRIVE
    for other in (y, z):
        ts = other.scenario.sample_time_s
        assert t_x <= first_stop_s(other) <= t_x + ts + 1e-9, other.drive.name
        assert other.columns["fault_code"][-1] == FaultCode.GROUP_STOP
    # each by its own stop mode: y ramps down (STOPPING, then SAFE_STOP at standstill), z's
    # torque is off at once
    y_states = set(y.columns["state"][y.columns["time_s"] > t_x])
    assert State.STOPPING in y_states and y.columns["state"][-1] == State.SAFE_STOP
    z_after = z.columns["time_s"] > t_x + z.scenario.sample_time_s
    assert State.STOPPING not in set(z.columns["state"][z_after])
    assert np.all(z.columns["applied_control"][z_after] == 0.0)


def test_an_axis_of_group_axis_is_neither_stopped_nor_stops_the_others() -> None:
    x, y, z = group_run(SafetyGroup.AXIS)
    assert first_stop_s(x) < np.inf and first_stop_s(z) < np.inf  # x and z: the group
    assert first_stop_s(y) == np.inf  # y runs on
    assert y.columns["state"][-1] == State.ADAPTIVE


def test_shipped_two_axis_scenarios_pair_with_their_configs_and_track() -> None:
    for config, scenario in (
        ("two-axes", "two-axes"),
        ("odrive-two-axes", "odrive-two-axes"),
    ):
        machine = load_config(ROOT / f"config/{config}.yaml")
        scenarios = load_scenarios(ROOT / f"config/scenarios/axes/{scenario}.yaml")
        results = simulate_axes(pair_axes(scenarios, machine))
        assert [r.drive.name for r in results] == [d.name for d in machine.axes]
        for r in results:
            assert r.summary["rms_tracking_error"] < 0.05, (config, r.drive.name)
            assert r.columns["state"][-1] == State.ADAPTIVE


def test_the_lesson_axis_of_the_two_axis_config_is_the_lesson() -> None:
    machine = load_config(ROOT / "config/two-axes.yaml")
    lesson = load_scenario(ROOT / "config/scenarios/lesson.yaml")
    x = simulate(lesson, machine.axes[0]).summary
    assert x["rms_tracking_error"] == simulate(lesson, DRIVE).summary["rms_tracking_error"]


def test_a_scenario_must_name_every_axis_of_the_config(tmp_path: Path) -> None:
    machine = load_config(ROOT / "config/two-axes.yaml")
    one = load_scenarios(ROOT / "config/scenarios/lesson.yaml")
    with pytest.raises(ConfigError, match=r"a scenario for each axis of .*two-axes\.yaml"):
        pair_axes(one, machine)
    x_only = MachineConfig(machine.source, machine.axes[:1])
    both = load_scenarios(ROOT / "config/scenarios/axes/two-axes.yaml")
    with pytest.raises(ConfigError, match=r"axes: expected axes the config .* has, got y"):
        pair_axes(both, x_only)


def test_drivectl_sim_prints_and_writes_each_axis(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["sim", str(ROOT / "config/scenarios/axes/two-axes.yaml")]
    args += ["--config", str(ROOT / "config/two-axes.yaml"), "--out", str(tmp_path)]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "axis x\nscenario            two-axes/x  (seed 14," in out
    assert "axis y\nscenario            two-axes/y  (seed 15," in out
    for name in ("x", "y"):
        assert (tmp_path / name / "samples.csv").is_file()
        assert (tmp_path / name / "summary.json").is_file()
