"""Benchmark: per-sample cost of the core step against a NumPy baseline.

    .venv/bin/python tools/bench_core.py [--steps N]

Each step is timed on its own with time.perf_counter_ns (the figure includes
the timer's own cost, printed as "timer overhead").  Inputs are the measured
velocities and references of the lesson scenario, replayed in a cycle (open
loop: the velocities do not answer the commands, so rls sees a plant that
jumps all the time and spends most samples with a twin on trial: its worst
case); and the same steps in closed loop with the lesson scenario's plant (its change at
15 s, the encoder's noise and quantum), the per-sample cost in service.  The
baseline is the lesson's loop body as written with NumPy arrays (theta and psi
as arrays, ``@`` for the prediction, ``np.clip`` for the projection).  The
simulator's rate is measured by tools/bench_loop.py.
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import random
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from drivectl import build_kind  # noqa: E402
from drivectl.build import make_loop  # noqa: E402
from drivectl.config import (  # noqa: E402
    RlsConfig,
    Scenario,
    at_sample_time,
    load_drive_config,
    load_scenario,
    with_kind,
)
from drivectl.core.loop import AdaptiveLoop  # noqa: E402
from drivectl.plant import PlantSchedule, quantize  # noqa: E402
from drivectl.service.reference_source import ProfileReference  # noqa: E402
from drivectl.sim import simulate  # noqa: E402


def percentile(sorted_ns: list[int], share: float) -> float:
    return float(sorted_ns[min(len(sorted_ns) - 1, int(share * len(sorted_ns)))])


def time_steps(
    step: Callable[[float, float], object], ys: list[float], rs: list[float]
) -> list[int]:
    clock = time.perf_counter_ns
    out = [0] * len(ys)
    gc.disable()
    try:
        for i, (y, r) in enumerate(zip(ys, rs, strict=True)):
            t0 = clock()
            step(y, r)
            out[i] = clock() - t0
    finally:
        gc.enable()
    out.sort()
    return out


def time_closed_loop(
    loop: AdaptiveLoop, scenario: Scenario, rs: list[float], seed: int = 1
) -> list[int]:
    """loop.step timed alone, the scenario's plant (its segments, process noise, encoder
    noise and quantum) closing the loop outside the timing, the scenario run in a cycle."""
    ts = scenario.sample_time_s
    schedule = PlantSchedule(scenario.plant.segments, ts)
    plants = [schedule.at(k * ts) for k in range(scenario.samples)]
    process = scenario.plant.process_noise_std
    noise = scenario.plant.measurement_noise_std
    quantum = scenario.plant.encoder_quantum
    rng = random.Random(seed)
    clock = time.perf_counter_ns
    out = [0] * len(rs)
    x = 0.0
    y = 0.0
    step = loop.step
    gc.disable()
    try:
        for i, r in enumerate(rs):
            t0 = clock()
            res = step(y, r)
            out[i] = clock() - t0
            a, b, d = plants[i % len(plants)]
            x = a * x + b * res.command + d + rng.gauss(0.0, process)
            y = quantize(x + rng.gauss(0.0, noise), quantum)
    finally:
        gc.enable()
    out.sort()
    return out


class NumpyLessonLoop:
    """The lesson's loop body with NumPy arrays: the baseline."""

    def __init__(self) -> None:
        self.theta = np.array([0.80, 0.35, 0.0])
        self.lo = np.array([0.0, 0.05, -1.50])
        self.hi = np.array([0.9995, 1.50, 1.50])
        self.a_m = float(np.exp(-0.02 / 0.20))
        self.b_m = 1.0 - self.a_m
        self.psi: np.ndarray | None = None

    def step(self, y: float, r: float) -> float:
        if self.psi is not None:
            eps = y - self.theta @ self.psi
            if abs(eps) > 0.015:
                self.theta = self.theta + 0.55 * self.psi * eps / (1.0 + self.psi @ self.psi)
                self.theta = np.clip(self.theta, self.lo, self.hi)
        a, b, d = self.theta
        u = float(np.clip(((self.a_m - a) * y + self.b_m * r - d) / max(b, 0.05), -5.0, 5.0))
        self.psi = np.array([y, u, 1.0])
        return u


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200_000)
    args = parser.parse_args()
    print(f"drivectl build              {build_kind()}")
    scenario = load_scenario(ROOT / "config/scenarios/lesson.yaml")
    drive = load_drive_config(ROOT / "config/drive.yaml")
    lesson = simulate(scenario, drive)
    reps = args.steps // scenario.samples + 1
    ys = (lesson.columns["velocity_measured"].tolist() * reps)[: args.steps]
    rs = (lesson.columns["reference"].tolist() * reps)[: args.steps]

    empty = time_steps(lambda y, r: None, ys, rs)
    ng_drive = dataclasses.replace(
        drive, estimator=with_kind(drive.estimator, "normalized_gradient")
    )
    core = time_steps(make_loop(ng_drive).step, ys, rs)
    rls_drive = dataclasses.replace(drive, estimator=with_kind(drive.estimator, "rls"))
    rls = time_steps(make_loop(rls_drive).step, ys, rs)
    core_closed = time_closed_loop(make_loop(ng_drive), scenario, rs)
    rls_closed = time_closed_loop(make_loop(rls_drive), scenario, rs)
    # the lesson at 1 ms: rls on block means (estimator.period), its reference at 1 ms
    fast = load_scenario(ROOT / "config/scenarios/lesson-1ms.yaml")
    fast_drive = at_sample_time(rls_drive, fast.sample_time_s)
    assert isinstance(fast_drive.estimator, RlsConfig)
    profile = ProfileReference(fast.reference, fast.sample_time_s, 0)
    fast_rs = [profile.at(k % fast.samples, 0.0)[0] for k in range(args.steps)]
    rls_fast = time_closed_loop(make_loop(fast_drive), fast, fast_rs)
    base = time_steps(NumpyLessonLoop().step, ys, rs)
    print(f"steps per measurement      {args.steps}")
    print(f"timer overhead             median {statistics.median(empty) / 1e3:.3f} us")
    for name, ns in (
        ("core step (NG)", core),
        ("core step (rls)", rls),
        ("closed loop (NG)", core_closed),
        ("closed loop (rls)", rls_closed),
        (f"closed loop (rls) 1 ms, m={fast_drive.estimator.block_samples(0.001)}", rls_fast),
        ("numpy lesson baseline", base),
    ):
        print(
            f"{name:<34} median {statistics.median(ns) / 1e3:.3f} us   "
            f"p99 {percentile(ns, 0.99) / 1e3:.3f} us"
        )
    print(f"speed-up (median)          {statistics.median(base) / statistics.median(core):.1f}x")


if __name__ == "__main__":
    main()
