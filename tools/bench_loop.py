"""Benchmark: the daemon's per-sample path without the bus, the simulator's rate, the stop time.

    .venv/bin/python tools/bench_loop.py [--frames N]

1. ``Controller.on_frame`` in a closed loop with the emulated drive, no bus
   between (decode and validate -> core step -> supervisor -> encode the
   command, with the 10 Hz status frame), each call timed with
   perf_counter_ns; median and p99.
2. ``drivectl sim`` throughput through the whole pipeline (virtual bus, both
   codecs, emulator) on the lesson scenario stretched to 300 s, and the set-up
   time of one run.
3. SIGTERM to exit of ``drivectl run --emulate`` (a real process), median of 3.
4. A telemetry row: ``Telemetry.add`` of those samples and the flush that formats and
   writes them, per row (the rule: it costs less than the sample it records).
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from drivectl import build_kind  # noqa: E402
from drivectl.build import make_emulator, make_host, make_protocol  # noqa: E402
from drivectl.config import load_drive_config, load_scenario  # noqa: E402
from drivectl.core.supervisor import State  # noqa: E402
from drivectl.service.controller import Controller, Sample  # noqa: E402
from drivectl.service.reference_source import ProfileReference  # noqa: E402
from drivectl.service.telemetry import Telemetry  # noqa: E402
from drivectl.sim import simulate  # noqa: E402


def per_sample(frames: int) -> tuple[list[int], Counter[str], list[Sample]]:
    """Time Controller.on_frame in a closed loop with the emulated drive (no bus between):
    the controller sees the feedback of its own commands, so it runs the path it runs in
    service (ADAPTIVE), not a replay it would distrust."""
    drive = load_drive_config(ROOT / "config/drive.yaml")
    lesson = load_scenario(ROOT / "config/scenarios/lesson.yaml")
    scenario = dataclasses.replace(lesson, duration_s=frames * lesson.sample_time_s)
    ctl = Controller(
        drive,
        make_protocol(drive),
        make_host(drive),
        ProfileReference(scenario.reference, drive.sample_time_s, 0),
    )
    emulator = make_emulator(scenario, drive, start_enabled=True, seed=1)
    clock = time.perf_counter_ns
    out = [0] * frames
    states: Counter[str] = Counter()
    samples: list[Sample] = []
    gc.collect()
    gc.disable()
    for k in range(frames):
        t = k * scenario.sample_time_s
        (feedback,) = emulator.publish()
        t0 = clock()
        handled = ctl.on_frame(feedback[0], feedback[1], t)
        out[k] = clock() - t0
        sent = handled.frames
        if handled.sample is not None:
            samples.append(handled.sample)
        states[State(ctl.safety.state).name] += 1
        for can_id, data in sent:
            emulator.on_frame(can_id, data, t)
        emulator.advance()
    gc.enable()
    assert not ctl.protocol.rejected()
    out.sort()
    return out, states, samples


def telemetry_row_us(samples: list[Sample]) -> float:
    """Telemetry.add of every sample, then the flush (formatting and writing), per row."""
    with tempfile.TemporaryDirectory() as tmp:
        telemetry = Telemetry(Path(tmp) / "telemetry.csv")
        t0 = time.perf_counter()
        for sample in samples:
            telemetry.add(sample, 5.0)
        telemetry.close()
        return (time.perf_counter() - t0) / len(samples) * 1e6


def sim_rate() -> tuple[float, float, int]:
    drive = load_drive_config(ROOT / "config/drive.yaml")
    lesson = load_scenario(ROOT / "config/scenarios/lesson.yaml")
    t0 = time.perf_counter()
    simulate(dataclasses.replace(lesson, duration_s=2.02), drive)  # 101 samples
    setup = time.perf_counter() - t0
    long = dataclasses.replace(lesson, duration_s=300.0)
    t0 = time.perf_counter()
    simulate(long, drive)
    return (long.samples + 1) / (time.perf_counter() - t0), setup, long.samples + 1


def stop_time() -> float:
    cmd = [
        sys.executable,
        "-m",
        "drivectl",
        "run",
        "--config",
        "config/drive.yaml",
        "--emulate",
        "config/scenarios/lesson.yaml",
    ]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(cmd, cwd=ROOT, stderr=subprocess.PIPE, text=True, env=env)
    assert proc.stderr is not None
    for line in proc.stderr:
        if "adaptive loop running" in line:
            break
    time.sleep(0.5)
    t0 = time.perf_counter()
    proc.send_signal(signal.SIGTERM)
    proc.stderr.read()
    code = proc.wait(10)
    elapsed = time.perf_counter() - t0
    assert code == 0, code
    return elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=100_000)
    args = parser.parse_args()
    print(f"drivectl build              {build_kind()}")
    ns, states, samples = per_sample(args.frames)
    print(f"daemon path per sample       {args.frames} frames (decode -> step -> encode)")
    print("  supervisor states: " + ", ".join(f"{n} {c}" for n, c in states.most_common()))
    p99 = ns[int(0.99 * len(ns))]
    print(
        f"  median {statistics.median(ns) / 1e3:.2f} us   p99 {p99 / 1e3:.2f} us"
        f"   max {ns[-1] / 1e3:.1f} us"
    )
    mean_us = sum(ns) / len(ns) / 1e3
    row_us = telemetry_row_us(samples)
    print(
        f"telemetry row                {row_us:.2f} us (add and flush), "
        f"{row_us / mean_us:.2f} x the mean sample's {mean_us:.2f} us"
    )
    rate, setup, n = sim_rate()
    print(
        f"simulator (pipeline)         {rate:,.0f} samples/s over {n} samples; "
        f"a 101-sample run {setup * 1e3:.0f} ms"
    )
    stops = sorted(stop_time() for _ in range(3))
    print(f"SIGTERM to exit              median {stops[1]:.3f} s  (max {stops[-1]:.3f} s of 3)")


if __name__ == "__main__":
    main()
