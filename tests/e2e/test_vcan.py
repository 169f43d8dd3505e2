"""The daemon and the emulator as separate processes on vcan0 (interface: socketcan)."""

from __future__ import annotations

import csv
import dataclasses
import math
import os
import signal
import subprocess
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

from drivectl.codec import DrivectlProfile, compile_dbc
from drivectl.config import load_drive_config, load_scenario
from drivectl.sim import simulate
from drivectl.transport import read_can_log

from .conftest import ROOT, drivectl

LAYOUTS = compile_dbc((ROOT / "config/drivectl.dbc").read_text())
SCENARIO = "config/scenarios/lesson-delay1.yaml"
CONFIG = "config/drive-delay1.yaml"
ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}


@contextmanager
def process(args: list[str], log: Path) -> Iterator[subprocess.Popen[str]]:
    with log.open("w") as out:
        proc = subprocess.Popen(
            args, cwd=ROOT, stdout=out, stderr=subprocess.STDOUT, text=True, env=ENV
        )
        try:
            yield proc
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait(10)


def emulate(channel: str, truth: Path, duration: str) -> list[str]:
    """The emulator process of these tests: the delay-1 lesson on ``channel``."""
    return drivectl(
        "emulate",
        SCENARIO,
        "--config",
        CONFIG,
        "--can-interface",
        "socketcan",
        "--can-channel",
        channel,
        "--truth",
        str(truth),
        "--duration",
        duration,
    )


def wait_for(path: Path, text: str, timeout_s: float = 120.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if path.exists() and text in path.read_text():
            return
        time.sleep(0.2)
    pytest.fail(f"{text!r} never appeared in {path}:\n{path.read_text() if path.exists() else ''}")


def commands(frames: list[tuple[int, bytes]]) -> list[tuple[float, bool]]:
    drive = DrivectlProfile(LAYOUTS, 1)
    out = []
    for can_id, data in frames:
        if can_id == 0x201:
            cmd = drive.decode_command(can_id, data)
            assert cmd is not None
            out.append((cmd.torque_nm, cmd.enable))
    return out


def tracking_rms(truth_csv: Path, telemetry_csv: Path, settle_s: float) -> float:
    """RMS of (true velocity - reference model); the daemon's rows aligned to the drive's."""
    truth = list(csv.DictReader(truth_csv.open()))
    rows = list(csv.DictReader(telemetry_csv.open()))
    measured = [float(r["velocity_measured"]) for r in truth]
    seen = [float(r["velocity_measured"]) for r in rows]
    offset = next(
        k
        for k in range(len(measured) - 20)
        if all(math.isclose(measured[k + j], seen[j], abs_tol=1e-6) for j in range(20))
    )
    err = [
        float(truth[offset + j]["velocity"]) - float(r["reference_model"])
        for j, r in enumerate(rows)
        if offset + j < len(truth) and float(r["time_s"]) >= settle_s
    ]
    return math.sqrt(sum(e * e for e in err) / len(err))


def test_tracks_like_the_sim_then_sigterm_puts_zero_torque_on_the_bus(
    vcan0: str, tmp_path: Path
) -> None:
    duration = 14.0
    truth, telemetry, canlog = (
        tmp_path / "truth.csv",
        tmp_path / "telemetry.csv",
        tmp_path / "run.log",
    )
    sniffed = tmp_path / "candump.log"
    # a third process on the bus: candump (can-utils), in the log format python-can reads
    with sniffed.open("w") as out:
        candump = subprocess.Popen(["candump", "-L", vcan0], stdout=out, stderr=subprocess.STDOUT)
    try:
        with process(
            drivectl(
                "run", "--config", CONFIG, "--telemetry", str(telemetry), "--can-log", str(canlog)
            ),
            tmp_path / "daemon.txt",
        ) as daemon:
            wait_for(tmp_path / "daemon.txt", "started:")
            with process(
                emulate(vcan0, truth, str(duration)),
                tmp_path / "emulator.txt",
            ) as emulator:
                assert emulator.wait(duration + 120) == 0
            daemon.send_signal(signal.SIGTERM)
            assert daemon.wait(30) == 0
        time.sleep(0.5)
    finally:
        candump.terminate()
        candump.wait(10)
    seen = [(f.can_id, f.data) for f in read_can_log(sniffed)]
    daemon_log = (tmp_path / "daemon.txt").read_text()
    assert "drive announces latch next_sample, input delay 1" in daemon_log
    assert "input_delay_samples is" not in daemon_log  # no delay mismatch warning
    # the emulator's run ended first: the supervisor saw the feedback stop
    assert "ADAPTIVE -> SAFE_STOP on feedback_lost" in daemon_log
    # a third process saw the stop: zero torque, enable off, twice
    assert commands(seen)[-2:] == [(0.0, False), (0.0, False)]
    # it tracked: within the sim's figure for the same settings (a real-time margin)
    rms = tracking_rms(truth, telemetry, 2.0)
    scenario = dataclasses.replace(load_scenario(ROOT / SCENARIO), duration_s=duration)
    sim = simulate(scenario, load_drive_config(ROOT / CONFIG)).summary["rms_tracking_error"]
    assert rms <= 1.25 * sim + 0.01, (rms, sim)
    # the candump log the daemon wrote replays through python-can and its frames are valid
    frames = read_can_log(canlog)
    ctl = DrivectlProfile(LAYOUTS, 1)
    feedback = [f for f in frames if f.can_id == 0x181]
    assert len(feedback) > 0.9 * duration / 0.02
    assert all(ctl.decode_feedback(f.can_id, f.data) is not None for f in feedback)
    assert commands([(f.can_id, f.data) for f in frames])[-2:] == [(0.0, False), (0.0, False)]


def test_sigkill_of_the_daemon_lets_the_drive_watchdog_zero_the_torque(
    vcan0: str, tmp_path: Path
) -> None:
    truth = tmp_path / "truth.csv"
    with process(drivectl("run", "--config", CONFIG), tmp_path / "daemon.txt") as daemon:
        wait_for(tmp_path / "daemon.txt", "started:")
        with process(
            emulate(vcan0, truth, "10"),
            tmp_path / "emulator.txt",
        ) as emulator:
            wait_for(tmp_path / "daemon.txt", "adaptive loop running")
            time.sleep(4.0)  # the reference is at 6 rad/s: real torque flows
            daemon.send_signal(signal.SIGKILL)
            assert emulator.wait(120) == 0
    rows = list(csv.DictReader(truth.open()))
    torque = [abs(float(r["applied_torque"])) for r in rows]
    tripped = [r["watchdog_tripped"] == "1" for r in rows]
    first_trip = tripped.index(True)
    last_torque = max(k for k in range(first_trip) if torque[k] > 0.05)
    # the watchdog (3 periods) zeroes the torque within its timeout plus one period
    assert first_trip - last_torque <= 4
    assert all(t == 0.0 for t in torque[first_trip:])
    assert "watchdog tripped" in (tmp_path / "emulator.txt").read_text()
