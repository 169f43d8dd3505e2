"""The robustness suite: the adaptive loop on motors that are not the lesson's model.

    .venv/bin/python tools/robustness.py [--sample-times 0.02,0.01,0.001] [--jobs 2]
                                         [--commission] [--ablate MEASURE] [--markdown]
                                         [SCENARIO ...]

Every scenario of ``config/scenarios/real/`` (friction and stiction, a two-mass resonance,
backlash, a torque lag, cogging, unmodelled dynamics, a dead time) runs through the
simulator (the daemon's path, the wire, the emulated drive) at each sample time, three
ways:

- ``adaptive``: ``config/drive.yaml`` at that sample time (its estimator, supervisor and
  fallback), on the scenario's motor;
- ``ideal``: the same config on the same motor without the scenario's effects (the
  lesson's first-order model, exact): what the loop does where its model holds;
- ``fixed PI``: drivectl's own PI (the fallback's, with its anti-windup and limits) with
  fixed gains and nothing adaptive, on the scenario's motor.  Its gains are tuned once
  per sample time on the nominal motor (the lesson's first plant segment, no effects):
  the (kp, ki) of least RMS tracking error against the reference model over a grid of
  9 x 9 around the pole-cancelling gains (kp from 1/4 to 4 times, the integral time from
  1/4 to 4 times the motor's time constant), refined once around the best.

Columns: the RMS tracking error (true speed - reference model, after the settle time) of
the adaptive loop, over the ideal plant's, over the fixed PI's; the share of the run in
each supervisor state; the seconds with the error bad (a 1 s window's RMS more than 3
times the ideal run's in the same window and over 0.15 rad/s) while ADAPTIVE all through;
fallbacks where the loop was fine (into FALLBACK with the error of the second before not
bad); the largest distance from the reference model while the reference is zero (a
runaway: a loop that only lags a step down to zero is not one).

``--ablate MEASURE`` runs the adaptive loop with one robustness measure taken out (the
ideal and fixed-PI runs keep the config as it is): ``rest-gate`` (the estimator learns
at rest too: ``estimator.rest_speed`` 0), ``tracking`` (no tracking and no-response
monitors: ``safety.tracking_sigmas`` infinite), ``trust-excitation`` (trust and the
fallback PI's model on small residuals alone: ``safety.excitation_level`` 0), ``falls``
(no limit on repeated falls: ``safety.max_falls`` a million), ``coulomb`` (no Coulomb
friction compensation: ``control.coulomb_friction`` 0).  ``--commission`` runs the adaptive
loop as a user would after ``drivectl identify`` on the scenario's first motor: the config
with the snippet's keys (estimator, delay, Coulomb friction) instead of drive.yaml's motor
(the ideal and fixed-PI runs as ever).  ``--markdown`` prints the table as the README has
it.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from itertools import repeat
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from drivectl.config import (  # noqa: E402
    DriveConfig,
    Scenario,
    at_sample_time,
    load_drive_config,
    load_scenario,
)
from drivectl.config.service import StartMode  # noqa: E402
from drivectl.core.fallback import gains_from_model  # noqa: E402
from drivectl.core.supervisor import State  # noqa: E402
from drivectl.core.zoh import discretize  # noqa: E402
from drivectl.sim import simulate  # noqa: E402

sys.path.insert(0, str(ROOT / "tools"))
from identify_scenarios import with_suggestion  # noqa: E402

REAL = ROOT / "config/scenarios/real"
LESSON = ROOT / "config/scenarios/lesson.yaml"
SAMPLE_TIMES = (0.02, 0.01, 0.001)
BAD_FACTOR, BAD_FLOOR = 3.0, 0.15  # a window's error is bad beyond both
WINDOW_S = 1.0


def at(scenario: Scenario, sample_time_s: float) -> Scenario:
    """The scenario at another sample time; a dead time kept at its share of the sample."""
    mechanics = scenario.plant.mechanics
    if mechanics is not None and mechanics.dead_time_s > 0.0:
        share = mechanics.dead_time_s / scenario.sample_time_s
        mechanics = dataclasses.replace(mechanics, dead_time_s=share * sample_time_s)
        plant = dataclasses.replace(scenario.plant, mechanics=mechanics)
        scenario = dataclasses.replace(scenario, plant=plant)
    return dataclasses.replace(scenario, sample_time_s=sample_time_s)


def ideal(scenario: Scenario) -> Scenario:
    return dataclasses.replace(scenario, plant=dataclasses.replace(scenario.plant, mechanics=None))


def config_at(sample_time_s: float) -> DriveConfig:
    drive = load_drive_config(ROOT / "config/drive.yaml")
    if math.isclose(drive.sample_time_s, sample_time_s):
        return drive
    return at_sample_time(drive, sample_time_s)


def fixed_pi(drive: DriveConfig, kp: float, ki: float) -> DriveConfig:
    """The config's fallback PI with these gains from the start, and nothing adaptive: it
    starts in FALLBACK, never trusts, never learns."""
    safety = dataclasses.replace(
        drive.service.safety,
        start_mode=StartMode.FALLBACK,
        fallback_kp=kp,
        fallback_ki=ki,
        fallback_learning=False,
        trust_time_s=1e9,
        tracking_sigmas=math.inf,  # (the supervisor's other monitors stay: feedback, speed)
    )
    return dataclasses.replace(drive, service=dataclasses.replace(drive.service, safety=safety))


def ablated(drive: DriveConfig, measure: str | None) -> DriveConfig:
    """The config with one robustness measure taken out (module doc), or as it is."""
    if measure is None:
        return drive
    if measure == "coulomb":
        control = dataclasses.replace(drive.control, coulomb_friction=0.0)
        return dataclasses.replace(drive, control=control)
    if measure == "rest-gate":
        estimator = dataclasses.replace(drive.estimator, rest_speed_rad_s=0.0)
        return dataclasses.replace(drive, estimator=estimator)
    off = {
        "tracking": {"tracking_sigmas": math.inf},
        "trust-excitation": {"excitation_level": 0.0},
        "falls": {"max_falls": 1_000_000},
    }[measure]
    safety = dataclasses.replace(drive.service.safety, **off)  # type: ignore[arg-type]
    return dataclasses.replace(drive, service=dataclasses.replace(drive.service, safety=safety))


ABLATIONS = ("rest-gate", "tracking", "trust-excitation", "falls", "coulomb")


def rms_error(columns: dict[str, np.ndarray], settle_s: float) -> float:
    t = columns["time_s"]
    e = (columns["velocity"] - columns["reference_model"])[t >= settle_s]
    e = e[np.isfinite(e)]
    return float(np.sqrt(np.mean(e * e))) if e.size else math.nan


def nominal(sample_time_s: float) -> Scenario:
    """The lesson's first motor, before its change at 15 s."""
    lesson = at(load_scenario(LESSON), sample_time_s)
    plant = dataclasses.replace(lesson.plant, segments=lesson.plant.segments[:1])
    return dataclasses.replace(lesson, plant=plant, duration_s=14.0)


def tune_pi(sample_time_s: float) -> tuple[float, float]:
    """The fixed PI's gains: least RMS tracking error on the nominal motor (module doc)."""
    scenario = nominal(sample_time_s)
    drive = config_at(sample_time_s)
    seg = scenario.plant.segments[0]
    plant = discretize(
        seg.inertia_kg_m2, seg.viscous_friction_nm_s, seg.torque_constant_nm, 0.0, sample_time_s
    )
    kp0, ki0 = gains_from_model(plant.a, plant.b, sample_time_s, drive.reference_time_constant_s)
    ti0 = kp0 / ki0

    def cost(kp: float, ti: float) -> float:
        result = simulate(scenario, fixed_pi(drive, kp, kp / ti), keep="all")
        return rms_error(result.columns, scenario.settle_time_s)

    best = (math.inf, kp0, ti0)
    span = np.geomspace(0.25, 4.0, 9)
    for fp in span:
        for ft in span:
            c = cost(kp0 * fp, ti0 * ft)
            if c < best[0]:
                best = (c, kp0 * fp, ti0 * ft)
    _, kp1, ti1 = best
    for fp in np.geomspace(0.7, 1.4, 5):
        for ft in np.geomspace(0.7, 1.4, 5):
            c = cost(kp1 * fp, ti1 * ft)
            if c < best[0]:
                best = (c, kp1 * fp, ti1 * ft)
    _, kp, ti = best
    return kp, kp / ti


def windows(columns: dict[str, np.ndarray], settle_s: float) -> list[np.ndarray]:
    t = columns["time_s"]
    edges = np.arange(settle_s, t[-1] + 1e-9, WINDOW_S)
    return [(t >= lo) & (t < lo + WINDOW_S) for lo in edges[:-1]]


def window_rms(columns: dict[str, np.ndarray], mask: np.ndarray) -> float:
    e = (columns["velocity"] - columns["reference_model"])[mask]
    e = e[np.isfinite(e)]
    return float(np.sqrt(np.mean(e * e))) if e.size else 0.0


@dataclass(frozen=True)
class Row:
    scenario: str
    ts_ms: float
    rms: float  # the adaptive loop's
    ideal: float  # the same config's on the motor without the scenario's effects
    pi: float  # the fixed PI's on the scenario's motor
    bad_adaptive_s: float  # seconds of bad error with the supervisor in ADAPTIVE all through
    needless_fallbacks: int  # into FALLBACK with the second before not bad
    runaway_at_zero: float  # the largest speed while the reference is zero
    shares: dict[str, float]  # of the run in each supervisor state
    flips: int  # ADAPTIVE -> FALLBACK transitions

    @property
    def vs_ideal(self) -> float:
        return self.rms / self.ideal

    @property
    def vs_pi(self) -> float:
        return self.rms / self.pi

    def line(self) -> str:
        sh = self.shares
        stopped = sh["STOPPING"] + sh["SAFE_STOP"] + sh["FAULT"]
        return (
            f"{self.scenario:22} {self.ts_ms:3g} ms  rms {self.rms:.4f}  ideal {self.ideal:.4f} "
            f"(x{self.vs_ideal:.2f})  pi {self.pi:.4f} (x{self.vs_pi:.2f})  "
            f"A {sh['ADAPTIVE']:.2f} F {sh['FALLBACK']:.2f} S {stopped:.2f}  flips {self.flips} "
            f"bad {self.bad_adaptive_s:g} s  needless {self.needless_fallbacks}  "
            f"zero {self.runaway_at_zero:.2f}"
        )


def case(
    path: Path,
    sample_time_s: float,
    gains: tuple[float, float],
    measure: str | None = None,
    commission: bool = False,
) -> Row:
    scenario = at(load_scenario(path), sample_time_s)
    drive = config_at(sample_time_s)
    settle = scenario.settle_time_s
    mine = with_suggestion(drive, scenario) if commission else drive
    run = simulate(scenario, ablated(mine, measure)).columns
    base = simulate(ideal(scenario), drive).columns
    pi = simulate(scenario, fixed_pi(drive, *gains)).columns
    state = run["state"]
    bad_adaptive = 0.0
    for mask in windows(run, settle):
        bad = window_rms(run, mask) > max(BAD_FACTOR * window_rms(base, mask), BAD_FLOOR)
        if bad and np.all(state[mask] == State.ADAPTIVE):
            bad_adaptive += WINDOW_S
    t = run["time_s"]
    into = np.flatnonzero((state[1:] == State.FALLBACK) & (state[:-1] == State.ADAPTIVE)) + 1
    needless = 0
    for k in into:
        before = (t >= t[k] - WINDOW_S) & (t < t[k])
        fine = window_rms(run, before) <= max(BAD_FACTOR * window_rms(base, before), BAD_FLOOR)
        needless += int(fine)
    at_zero = run["reference"] == 0.0
    off_model = np.abs(run["velocity"] - run["reference_model"])[at_zero]
    runaway = float(np.max(off_model)) if off_model.size else 0.0
    return Row(
        scenario=scenario.name,
        ts_ms=sample_time_s * 1e3,
        rms=rms_error(run, settle),
        ideal=rms_error(base, settle),
        pi=rms_error(pi, settle),
        bad_adaptive_s=bad_adaptive,
        needless_fallbacks=needless,
        runaway_at_zero=runaway,
        shares={s.name: float(np.mean(state == s)) for s in State},
        flips=len(into),
    )


def markdown(rows: list[Row]) -> str:
    """The table as the README has it."""
    head = (
        "| motor | Ts | RMS rad/s | x ideal | x fixed PI | ADAPTIVE / FALLBACK / stopped "
        "| flips | bad s in ADAPTIVE | needless fallbacks | off the model at r = 0 |\n"
        "|---|---|---|---|---|---|---|---|---|---|"
    )
    lines = [head]
    for r in rows:
        sh = r.shares
        stopped = sh["STOPPING"] + sh["SAFE_STOP"] + sh["FAULT"]
        lines.append(
            f"| {r.scenario} | {r.ts_ms:g} ms | {r.rms:.4f} | {r.vs_ideal:.2f} | {r.vs_pi:.2f} "
            f"| {sh['ADAPTIVE']:.0%} / {sh['FALLBACK']:.0%} / {stopped:.0%} | {r.flips} "
            f"| {r.bad_adaptive_s:g} | {r.needless_fallbacks} | {r.runaway_at_zero:.2f} |"
        )
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scenarios", nargs="*", type=Path)
    parser.add_argument("--sample-times", default=",".join(str(t) for t in SAMPLE_TIMES))
    parser.add_argument("--ablate", choices=ABLATIONS, help="take one measure out (doc)")
    parser.add_argument("--jobs", type=int, default=1, help="processes (default 1)")
    parser.add_argument(
        "--commission", action="store_true", help="the config from identify's snippet (doc)"
    )
    parser.add_argument("--markdown", action="store_true", help="print the README's table")
    args = parser.parse_args()
    paths = args.scenarios or sorted(REAL.glob("*.yaml"))
    times = [float(x) for x in args.sample_times.split(",")]
    if args.commission:
        print("# commissioned: each motor's config from drivectl identify's snippet", flush=True)
    if args.ablate:
        print(f"# without {args.ablate}", flush=True)
    rows = []
    with ProcessPoolExecutor(args.jobs) as pool:
        for ts in times:
            gains = tune_pi(ts)
            print(
                f"# Ts {ts * 1e3:g} ms: fixed PI kp {gains[0]:.4g}, ki {gains[1]:.4g} /s",
                flush=True,
            )
            runs = pool.map(
                case, paths, repeat(ts), repeat(gains), repeat(args.ablate), repeat(args.commission)
            )
            for row in runs:
                rows.append(row)
                print(row.line(), flush=True)
    worst = max(rows, key=lambda r: r.vs_pi)
    bad = sum(r.bad_adaptive_s for r in rows)
    needless = sum(r.needless_fallbacks for r in rows)
    over = sum(1 for r in rows if r.vs_pi > 1.25)
    print(
        f"# worst adaptive / fixed PI {worst.vs_pi:.3g} ({worst.scenario}, {worst.ts_ms:g} ms); "
        f"runs over 1.25x the fixed PI {over} of {len(rows)}; bad seconds in ADAPTIVE {bad:g}; "
        f"needless fallbacks {needless}; largest off the model at r = 0 "
        f"{max(r.runaway_at_zero for r in rows):.2f} rad/s"
    )
    if args.markdown:
        print(markdown(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
