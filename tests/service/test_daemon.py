"""The daemon in real time (wall clock) over the virtual bus, the emulator in a thread."""

from __future__ import annotations

import csv
import dataclasses
import logging
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import can
import pytest

from drivectl.build import make_emulator
from drivectl.codec import DrivectlProfile, DriveFeedback, compile_dbc
from drivectl.config import load_drive_config, load_scenario
from drivectl.emulator.runner import run_emulator
from drivectl.service.daemon import Daemon
from drivectl.transport import Transport, read_can_log, unique_virtual_channel

ROOT = Path(__file__).resolve().parents[2]
LAYOUTS = compile_dbc((ROOT / "config/drivectl.dbc").read_text())


def decode_commands(frames: list[tuple[int, bytes]]) -> list[tuple[float, bool]]:
    drive = DrivectlProfile(LAYOUTS, 1)
    out = []
    for can_id, data in frames:
        if can_id == 0x201:
            cmd = drive.decode_command(can_id, data)
            assert cmd is not None, "the daemon sent an invalid command"
            out.append((cmd.torque_nm, cmd.enable))
    return out


def test_real_time_loop_timer_latency_report_and_stop(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    caplog.set_level(logging.INFO, logger="drivectl")
    channel = unique_virtual_channel("rt-test")
    drive = load_drive_config(ROOT / "config/drive.yaml")
    drive = dataclasses.replace(
        drive,
        service=dataclasses.replace(
            drive.service,
            can={"interface": "virtual", "channel": channel},
            telemetry=tmp_path / "telemetry.csv",
            log_interval_s=1.0,
        ),
    )
    scenario = load_scenario(ROOT / "config/scenarios/lesson.yaml")
    duration_s = 3.0
    sniffer = can.Bus(interface="virtual", channel=channel)
    emu_bus = Transport.virtual(channel, [0x201])
    daemon = Daemon(drive)
    daemon_thread = threading.Thread(target=daemon.run, daemon=True)
    daemon_thread.start()
    try:
        emulator = run_emulator(
            scenario,
            emu_bus,
            make_emulator(scenario, drive),
            duration_s=duration_s,
            truth_path=tmp_path / "truth.csv",
        )
        time.sleep(0.1)
        daemon.stop.set()  # what the SIGTERM handler does
        daemon_thread.join(5.0)
        assert not daemon_thread.is_alive()
        seen = []
        while (m := sniffer.recv(0.0)) is not None:
            seen.append((m.arbitration_id, bytes(m.data), m.timestamp))
    finally:
        sniffer.shutdown()
        emu_bus.close()
        daemon.transport.close()

    n = round(duration_s / scenario.sample_time_s)
    feedback = [s for s in seen if s[0] == 0x181]
    assert len(feedback) == n + 1
    # an absolute-deadline timer: n periods from the first frame to the last (generous bound)
    elapsed = feedback[-1][2] - feedback[0][2]
    assert 0.9 * n * scenario.sample_time_s < elapsed < 1.1 * n * scenario.sample_time_s

    commands = decode_commands([(i, d) for i, d, _ in seen])
    assert commands[-2:] == [(0.0, False), (0.0, False)]
    assert any(abs(u) > 0.1 for u, _ in commands)

    # telemetry: one row per sample the loop processed, none lost
    with (tmp_path / "telemetry.csv").open() as f:
        rows = list(csv.DictReader(f))
    # feedback frame k+1 carries the state truth[k] ends in; frame 0 goes out disabled
    with (tmp_path / "truth.csv").open() as f:
        truth = list(csv.DictReader(f))
    assert len(truth) == emulator.k  # streamed, a row per sample
    enabled_feedback = sum(1 for row in truth if row["enabled"] == "1")
    assert len(rows) == daemon.stats.samples == enabled_feedback
    assert [float(r["time_s"]) for r in rows[:3]] == pytest.approx([0.0, 0.02, 0.04])

    # the latency report: p50 <= p99 <= max, in the log every log_interval
    reports = daemon.stats.latency_reports
    assert len(reports) >= 2
    for count, p50, p99, peak in reports:
        assert count > 0 and 0 < p50 <= p99 <= peak
    assert any("latency p50" in r.getMessage() for r in caplog.records)

    # and it tracks: the emulator's true velocity follows the lesson's step to 6 rad/s
    late = [float(r["velocity"]) for r in truth if 2.8 <= float(r["time_s"]) < 3.0]
    assert late and all(5.5 < v < 6.5 for v in late)


@pytest.mark.skipif(sys.platform != "linux", reason="POSIX signals")
def test_sigterm_sends_zero_torque_twice_flushes_and_exits_0(tmp_path: Path) -> None:
    log_path = tmp_path / "run.log"
    telemetry = tmp_path / "telemetry.csv"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "drivectl",
            "run",
            "--config",
            "config/drive.yaml",
            "--emulate",
            "config/scenarios/lesson.yaml",
            "--can-log",
            str(log_path),
            "--telemetry",
            str(telemetry),
        ],
        cwd=ROOT,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    try:
        assert proc.stderr is not None
        for line in proc.stderr:
            if "adaptive loop running" in line:
                break
        else:
            pytest.fail("the daemon never started its loop")
        time.sleep(1.0)
        proc.send_signal(signal.SIGTERM)
        rest = proc.stderr.read()
        assert proc.wait(timeout=10) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
    assert "signal SIGTERM: stopping" in rest
    assert "Traceback" not in rest
    frames = read_can_log(log_path)
    commands = decode_commands([(f.can_id, f.data) for f in frames])
    assert commands[-2:] == [(0.0, False), (0.0, False)]
    stops = [f.timestamp_s for f in frames if f.can_id == 0x201][-2:]
    assert stops[1] > stops[0]
    # every feedback sample the loop ran on has its telemetry row: every frame from the
    # first that reports the drive enabled (the ones before, while the drive comes up, are
    # not samples; how many depends on when the emulator's thread saw the enable)
    rows = list(csv.DictReader(telemetry.open()))
    ctl = DrivectlProfile(LAYOUTS, 1)
    feedback = [ctl.decode_feedback(f.can_id, f.data) for f in frames if f.can_id == 0x181]
    enabled = [fb is not None and fb.enabled for fb in feedback]
    assert True in enabled
    assert len(rows) == len(feedback) - enabled.index(True)
    assert f"telemetry: {len(rows)} rows" in rest


def test_feedback_queued_before_the_loop_starts_is_dropped_not_answered(
    caplog: pytest.LogCaptureFixture,
) -> None:
    """A drive that streams while drivectl starts: what its socket held when the loop began
    (through the warm-up) is stale and dropped; none of it is answered with a command."""
    caplog.set_level(logging.INFO, logger="drivectl")
    channel = unique_virtual_channel("stale-test")
    drive = load_drive_config(ROOT / "config/drive.yaml")
    service = dataclasses.replace(drive.service, can={"interface": "virtual", "channel": channel})
    daemon = Daemon(dataclasses.replace(drive, service=service))
    sniffer = can.Bus(interface="virtual", channel=channel)
    ours = DrivectlProfile(LAYOUTS, 1)
    try:
        with Transport.virtual(channel, []) as drive_bus:
            for _ in range(5):  # ready, enabled: what the controller would answer at once
                fb = DriveFeedback(0.0, True, False, False, False, 0, 0)
                drive_bus.send(ours.feedback_id, ours.encode_feedback(fb))
            assert daemon.run(duration_s=0.2) == 0
        seen = []
        while (m := sniffer.recv(0.0)) is not None:
            seen.append((m.arbitration_id, bytes(m.data)))
    finally:
        sniffer.shutdown()
        daemon.transport.close()
    assert "5 frames received before the loop started dropped (stale)" in caplog.text
    assert daemon.stats.samples == 0
    # only the stop's two frames: zero torque, enable off
    assert decode_commands(seen) == [(0.0, False), (0.0, False)]
