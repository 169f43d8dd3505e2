"""drivectl identify on every shipped scenario's first motor, in the simulator: the fit's
worst errors over several seeds, and the tracking of a config with the suggested keys
against the shipped config (the median RMS over eight seeds: at 1 ms a rare transient of
rls's, in either config, makes a mean of a few seeds chance). Prints a Markdown table.

    .venv/bin/python tools/identify_scenarios.py [--seeds 10]
    .venv/bin/python tools/identify_scenarios.py --real

``--real``: what identify says of each robustness-suite motor (``config/scenarios/real/``,
and the lesson's) at 20, 10 and 1 ms: the Coulomb friction and what the model lacks.
"""

from __future__ import annotations

import argparse
import dataclasses
import glob
from pathlib import Path

import numpy as np

from drivectl.config import (
    DriveConfig,
    RlsConfig,
    Scenario,
    load_config,
    load_scenario,
    load_scenarios,
)
from drivectl.config.model import at_sample_time
from drivectl.config.service import DelayMismatch
from drivectl.core.zoh import discretize
from drivectl.identify import Options, analyse, run_sim, settings, steps_for
from drivectl.sim import simulate

ROOT = Path(__file__).resolve().parents[1]
REAL = ROOT / "config/scenarios/real"
AXES = {
    "two-axes.yaml": "config/two-axes.yaml",
    "odrive-two-axes.yaml": "config/odrive-two-axes.yaml",
}


def shipped_config(path: str, scenario: Scenario) -> tuple[Path, DriveConfig]:
    """The config each scenario ships for (README): its axis of a multi-axis config, the
    delay-1 config for the delay-1 scenarios, else drive.yaml at the scenario's sample time
    (also tests/test_identify.py's)."""
    name = Path(path).name
    if name in AXES:
        file = ROOT / AXES[name]
        return file, load_config(file).axis(str(scenario.axis))
    file = ROOT / ("config/drive-delay1.yaml" if "delay1" in name else "config/drive.yaml")
    drive = load_config(file).axes[0]
    if abs(drive.sample_time_s - scenario.sample_time_s) > 1e-12:
        drive = at_sample_time(drive, scenario.sample_time_s)
    return file, drive


def first_segment(scenario: Scenario) -> Scenario:
    """The scenario's first motor throughout, without its faults."""
    plant = dataclasses.replace(scenario.plant, segments=scenario.plant.segments[:1])
    return dataclasses.replace(scenario, plant=plant, faults=())


def truth(scenario: Scenario) -> tuple[float, float, float]:
    """The sampled (a, b, d) of the scenario's first motor."""
    s = scenario.plant.segments[0]
    theta = discretize(
        s.inertia_kg_m2,
        s.viscous_friction_nm_s,
        s.torque_constant_nm,
        s.load_torque_nm,
        scenario.sample_time_s,
    )
    return theta.a, theta.b, theta.d


def with_suggestion(drive: DriveConfig, scenario: Scenario) -> DriveConfig:
    """The config with identify's estimator keys, delay, Coulomb friction and delay check
    (its reference model kept); also tools/robustness.py's --commission."""
    options = Options()
    report = analyse(
        run_sim(first_segment(scenario), drive, options), drive, steps_for(drive, options, scenario)
    )
    s = report.suggestion
    assert isinstance(drive.estimator, RlsConfig)  # (the shipped configs' kind)
    est = dataclasses.replace(
        drive.estimator,
        initial=s.initial,
        initial_spread=s.initial_spread,
        bounds=s.bounds,
        physical=None,
        dead_zone=drive.estimator.dead_zone if s.dead_zone_rad_s is None else s.dead_zone_rad_s,
    )
    control = dataclasses.replace(
        drive.control,
        input_delay_samples=s.input_delay_samples,
        coulomb_friction=s.coulomb_friction,
    )
    service = drive.service
    if report.lag_in_the_drive:  # (the snippet's safety.delay_mismatch: warn)
        safety = dataclasses.replace(service.safety, delay_mismatch=DelayMismatch.WARN)
        service = dataclasses.replace(service, safety=safety)
    return dataclasses.replace(drive, estimator=est, control=control, service=service)


def tracking(scenario: Scenario, drive: DriveConfig, seeds: list[int]) -> float:
    return float(
        np.median([simulate(scenario, drive, seed=s).summary["rms_tracking_error"] for s in seeds])
    )


def real_motors() -> None:
    """The --real table (README, "What the model lacks")."""
    from robustness import at, config_at  # (tools/robustness.py: the suite's own resampling)

    paths = [ROOT / "config/scenarios/lesson.yaml", *sorted(REAL.glob("*.yaml"))]
    print("| motor | Ts | Coulomb friction | what the model lacks |")
    print("|---|---|---|---|")
    for ts in (0.02, 0.01, 0.001):
        drive = config_at(ts)
        for path in paths:
            scenario = at(load_scenario(path), ts)
            options = Options()
            outcome = run_sim(first_segment(scenario), drive, options)
            report = analyse(outcome, drive, steps_for(drive, options, scenario))
            found = report.lacks
            said = [
                f"rings at {found.resonance.frequency_hz:.2g} Hz" if found.resonance else "",
                f"cogging, {found.harmonic.cycles_per_rev}" if found.harmonic else "",
                "lag" if found.lag else "",
                f"bursts (kurtosis {found.kurtosis:.2g})" if found.kurtosis else "",
            ]
            fc = report.found.best.coulomb_torque
            print(
                f"| {path.stem} | {ts * 1e3:g} ms | {report.coulomb.name.lower()} {fc:.3f} "
                f"| {', '.join(s for s in said if s) or '(none)'} |"
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--real", action="store_true", help="the robustness motors (doc)")
    args = parser.parse_args()
    if args.real:
        real_motors()
        return
    files = sorted(glob.glob(str(ROOT / "config/scenarios/*.yaml")))
    files += sorted(glob.glob(str(ROOT / "config/scenarios/axes/*.yaml")))
    print(
        f"| scenario | Ts | worst error over {args.seeds} seeds: a, b, d | d's in torque "
        "(share of the amplitude) | delay right | tracking: snippet / shipped |"
    )
    print("|---|---|---|---|---|---|")
    for path in files:
        for sc in load_scenarios(path):
            drive = shipped_config(path, sc)[1]
            true = np.array(truth(sc))
            amplitude = settings(drive, Options()).amplitude
            errors, torque_err, right = [], [], 0
            for seed in range(args.seeds):
                run = dataclasses.replace(first_segment(sc), seed=sc.seed + seed)
                outcome = run_sim(run, drive, Options(seed=seed + 1))
                best = analyse(outcome, drive, ((0.0, 5.0),)).found.best
                found = np.array([best.a, best.b, best.d])
                scale = np.where(true == 0.0, 1.0, np.abs(true))
                errors.append(np.abs(found - true) / scale)
                torque_err.append(abs(best.d - true[2]) / abs(true[1]) / amplitude)
                right += best.delay_samples == sc.plant.input_delay_samples
            e = np.max(errors, axis=0) * 100.0
            d_text = f"{e[2]:.1f} %" if true[2] != 0.0 else "(d = 0)"
            name = Path(path).stem + (f" {sc.axis}" if sc.axis else "")
            if sc.axis is None:
                seeds = [sc.seed, *range(101, 108)]
                ours = with_suggestion(drive, sc)
                start = sc.initial_estimate  # (wrong-initial's: outside what identify found)
                mine = sc
                if start is not None and not ours.estimator.bounds.contains(*start):
                    mine = dataclasses.replace(sc, initial_estimate=None)
                ratio = tracking(mine, ours, seeds) / tracking(sc, drive, seeds)
                track = f"{ratio:.2f}"
            else:
                track = "(several axes)"
            print(
                f"| {name} | {sc.sample_time_s * 1e3:g} ms | {e[0]:.3f} %, {e[1]:.2f} %, "
                f"{d_text} | {max(torque_err) * 100:.2f} % | {right}/{args.seeds} | {track} |"
            )


if __name__ == "__main__":
    main()
