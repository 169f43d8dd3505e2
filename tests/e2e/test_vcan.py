"""The daemon and the emulator as separate processes on vcan0 (interface: socketcan)."""

from __future__ import annotations

import csv
import dataclasses
import math
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

from drivectl.codec import DrivectlProfile, Setpoint, compile_dbc
from drivectl.config import load_drive_config, load_scenario
from drivectl.sim import simulate
from drivectl.transport import RxFrame, Transport, read_can_log

from .conftest import ROOT, drivectl

LAYOUTS = compile_dbc((ROOT / "config/drivectl.dbc").read_text())
SCENARIO = "config/scenarios/lesson-delay1.yaml"
CONFIG = "config/drive-delay1.yaml"
ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}


# A staged process: ``drivectl ARGS`` run by cli.main in a Python that does the command's
# imports first, then waits for a line on stdin (go()).  A process's start-up is 15 s of
# TCG (Python, numpy, cantools, python-can): staged, it overlaps the start-up of the one
# this one must wait for (the daemon listening, the drive booted) instead of following it.
STAGE = """
import importlib, sys
for name in sys.argv[1].split(","):
    importlib.import_module(name)
from drivectl.cli import main
print("staged: imports done", flush=True)
sys.stdin.readline()
sys.argv[0] = "drivectl"
sys.exit(main(sys.argv[2:]))
"""
PRELOAD = {  # (python-can imports an interface's module when the bus opens)
    "emulate": "drivectl.build,drivectl.emulator.runner,drivectl.sim,can.interfaces.socketcan",
    "run": "drivectl.service.daemon,drivectl.logs,can.interfaces.socketcan",
}


def staged(args: list[str]) -> list[str]:
    assert args[:3] == drivectl(), args
    return [sys.executable, "-c", STAGE, PRELOAD[args[3]], *args[3:]]


def go(proc: subprocess.Popen[str], log: Path) -> None:
    """Release a staged process once its imports are done."""
    wait_for(log, "staged: imports done")
    assert proc.stdin is not None
    proc.stdin.write("\n")
    proc.stdin.flush()


@contextmanager
def process(args: list[str], log: Path, *, stage: bool = False) -> Iterator[subprocess.Popen[str]]:
    """``args`` as a process with its output in ``log``, killed at the end if still running;
    ``stage``: staged (above), to be released by go()."""
    with log.open("w") as out:
        proc = subprocess.Popen(
            staged(args) if stage else args,
            cwd=ROOT,
            stdin=subprocess.PIPE if stage else None,
            stdout=out,
            stderr=subprocess.STDOUT,
            text=True,
            env=ENV,
        )
        try:
            yield proc
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait(10)


# The emulated drives' command watchdog in the VM tests: 1 s instead of the default 3
# periods, which TCG's stalls (60 to 80 ms at the first samples, 0.34 s in one CI run's
# identify, a second at times in a process's first seconds) trip at random, stopping runs
# that test something else; the tests of the watchdog itself (SIGKILL) keep the default.
VM_WATCHDOG = ["--watchdog-timeout", "1.0"]


def emulate(
    channel: str,
    truth: Path,
    duration: str,
    scenario: str = SCENARIO,
    config: str = CONFIG,
    watchdog: list[str] = VM_WATCHDOG,
) -> list[str]:
    """The emulator process of these tests: the delay-1 lesson on ``channel``
    (``watchdog=[]``: the drive's own)."""
    return [
        *drivectl(
            "emulate",
            scenario,
            "--config",
            config,
            "--can-interface",
            "socketcan",
            "--can-channel",
            channel,
            "--truth",
            str(truth),
            "--duration",
            duration,
        ),
        *watchdog,
    ]


def wait_until(done: Callable[[], bool], what: str, timeout_s: float = 120.0) -> None:
    """Until ``done()`` (asked every 0.1 s): the VM tests wait for events, not for a time
    (``timeout_s`` only bounds a hang; how slow the VM is today decides nothing else)."""
    deadline = time.monotonic() + timeout_s
    while not done():
        if time.monotonic() > deadline:
            pytest.fail(f"waited {timeout_s:g} s for {what}")
        time.sleep(0.1)


def wait_for(path: Path, text: str, timeout_s: float = 120.0) -> None:
    def seen() -> bool:
        return path.exists() and text in path.read_text()

    if not seen():
        try:
            wait_until(seen, f"{text!r} in {path}", timeout_s)
        except pytest.fail.Exception:
            shown = path.read_text() if path.exists() else ""
            pytest.fail(f"{text!r} never appeared in {path}:\n{shown}")


def loop_time_s(telemetry_csv: Path) -> float:
    """How far the daemon's loop has gone: the last telemetry row's time_s (the file is
    flushed every second), or -1 before the first row."""
    if not telemetry_csv.exists():
        return -1.0
    lines = telemetry_csv.read_text().splitlines()
    last = lines[-1].split(",", 1)[0] if len(lines) > 1 else ""
    try:
        return float(last)
    except ValueError:  # (a line being written)
        return float(lines[-2].split(",", 1)[0]) if len(lines) > 2 else -1.0


def wait_for_loop_time(telemetry_csv: Path, seconds: float, timeout_s: float = 180.0) -> None:
    """Until the daemon's loop has run ``seconds`` since the drive was enabled, by its own
    telemetry: a VM stall makes the wait longer, not the run shorter."""
    wait_until(
        lambda: loop_time_s(telemetry_csv) >= seconds,
        f"{seconds:g} s of the loop in {telemetry_csv}",
        timeout_s,
    )


MARKER_ID = 0x7FF  # no data, an id nothing here uses: the last frame a test sends


def bus_settled(channel: str, candump_log: Path) -> None:
    """Until every frame sent on ``channel`` so far is in candump's log (line-buffered:
    ``sniffing``): a marker frame, sent now and again every 0.2 s until candump has logged
    one (a bus delivers in order; the first may come before candump listens)."""
    text = f"{MARKER_ID:03X}#"
    seen = candump_log.read_text().count(text) if candump_log.exists() else 0
    with Transport.open({"interface": "socketcan", "channel": channel}, []) as bus:
        deadline = time.monotonic() + 120.0
        while candump_log.read_text().count(text) <= seen:
            assert time.monotonic() < deadline, f"candump never logged {text} in {candump_log}"
            assert bus.send(MARKER_ID, b"")
            time.sleep(0.2)


def commands(frames: list[tuple[int, bytes]]) -> list[tuple[float, bool]]:
    drive = DrivectlProfile(LAYOUTS, 1)
    out = []
    for can_id, data in frames:
        if can_id == 0x201:
            cmd = drive.decode_command(can_id, data)
            assert cmd is not None
            out.append((cmd.torque_nm, cmd.enable))
    return out


def diagnose(telemetry_csv: Path, daemon_log: str, emulator_log: str = "") -> str:
    """What a failed tracking check needs: the largest prediction errors with their
    sample's latency and estimates, late samples, the daemon's status lines, the
    emulator's warnings."""
    rows = list(csv.DictReader(telemetry_csv.open()))
    worst = sorted(rows, key=lambda r: -abs(float(r["prediction_error"] or 0.0)))[:8]
    late = sum(float(r["latency_us"] or 0.0) > 5000.0 for r in rows)
    lines = [
        f"t {r['time_s']} eps {r['prediction_error']} latency {r['latency_us']} us "
        f"a {r['a_hat']} b {r['b_hat']} d {r['d_hat']} state {r['state']}"
        for r in worst
    ]
    status = [line for line in daemon_log.splitlines() if "status:" in line or "supervisor" in line]
    drive = [line for line in emulator_log.splitlines() if "WARNING" in line or "ERROR" in line]
    return "\n".join([f"{late} of {len(rows)} samples over 5 ms", *lines, *status[-8:], *drive])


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
    run = ["run", "--config", CONFIG, "--telemetry", str(telemetry), "--can-log", str(canlog)]
    sniffed = tmp_path / "candump.log"
    # a third process on the bus: candump (can-utils), in the log format python-can reads
    with (
        sniffing(vcan0, sniffed),
        process(drivectl(*run), tmp_path / "daemon.txt") as daemon,
        process(
            emulate(vcan0, truth, str(duration)), tmp_path / "emulator.txt", stage=True
        ) as emulator,
    ):
        wait_for(tmp_path / "daemon.txt", "warmed up:")
        go(emulator, tmp_path / "emulator.txt")
        assert emulator.wait(duration + 120) == 0
        daemon.send_signal(signal.SIGTERM)
        assert daemon.wait(30) == 0
    seen = [(f.can_id, f.data) for f in read_can_log(sniffed)]
    daemon_log = (tmp_path / "daemon.txt").read_text()
    assert "drive announces latch next_sample, input delay 1" in daemon_log
    assert "input_delay_samples is" not in daemon_log  # no delay mismatch warning
    # the emulator's run ended first: the supervisor saw the feedback stop
    assert "ADAPTIVE -> SAFE_STOP on feedback_lost" in daemon_log, diagnose(telemetry, daemon_log)
    # a third process saw the stop: zero torque, enable off, twice
    assert commands(seen)[-2:] == [(0.0, False), (0.0, False)]
    # it tracked: within the sim's figure for the same settings (a real-time margin), from
    # 3 s: the first step (at 2 s) is taken with what rls learnt at rest, from noise, and
    # its second varies from 0.02 to 0.11 rad/s RMS with the noise's realisation (40 seeds
    # of the sim), which a real-time run does not reproduce sample for sample
    rms = tracking_rms(truth, telemetry, 3.0)
    scenario = dataclasses.replace(
        load_scenario(ROOT / SCENARIO), duration_s=duration, settle_time_s=3.0
    )
    sim = simulate(scenario, load_drive_config(ROOT / CONFIG)).summary["rms_tracking_error"]
    if rms > 1.25 * sim + 0.01:
        why = diagnose(telemetry, daemon_log, (tmp_path / "emulator.txt").read_text())
        pytest.fail(f"tracking {rms:.5f} rad/s against the sim's {sim:.5f}\n{why}")
    # the candump log the daemon wrote replays through python-can and its frames are valid
    frames = read_can_log(canlog)
    ctl = DrivectlProfile(LAYOUTS, 1)
    feedback = [f for f in frames if f.can_id == 0x181]
    assert len(feedback) > 0.9 * duration / 0.02
    assert all(ctl.decode_feedback(f.can_id, f.data) is not None for f in feedback)
    assert commands([(f.can_id, f.data) for f in frames])[-2:] == [(0.0, False), (0.0, False)]


def sigkill_mid_run(
    daemon_args: list[str],
    emulator_args: list[str],
    tmp_path: Path,
    running: tuple[str, ...] = ("adaptive loop running",),
) -> None:
    """The daemon (with telemetry), then the (staged) emulator once it warmed up; SIGKILL
    once every line of ``running`` appeared and the loop has run 4 s (its telemetry: the
    reference at 6 rad/s, real torque flows), and the emulator's run to its end (its
    watchdog's doing)."""
    telemetry = tmp_path / "telemetry.csv"
    with (
        process([*daemon_args, "--telemetry", str(telemetry)], tmp_path / "daemon.txt") as daemon,
        process(emulator_args, tmp_path / "emulator.txt", stage=True) as emulator,
    ):
        wait_for(tmp_path / "daemon.txt", "warmed up:")
        go(emulator, tmp_path / "emulator.txt")
        for line in running:
            wait_for(tmp_path / "daemon.txt", line)
        for axis_telemetry in telemetry_files(telemetry, len(running)):
            wait_for_loop_time(axis_telemetry, 4.0)
        daemon.send_signal(signal.SIGKILL)
        assert emulator.wait(120) == 0


def up_to_speed(telemetry_csv: Path, speed_rad_s: float) -> bool:
    """Does the daemon's telemetry (flushed every second) show the speed past this?"""
    if not telemetry_csv.exists():
        return False
    rows = list(csv.DictReader(telemetry_csv.open()))
    return any(float(r["velocity_measured"] or 0.0) > speed_rad_s for r in rows[-50:])


def telemetry_files(path: Path, axes: int) -> list[Path]:
    """``--telemetry PATH``'s files: PATH itself, or one per axis (PATH-NAME.csv) with
    several."""
    if axes == 1:
        return [path]
    wait_until(lambda: len(list(path.parent.glob(f"{path.stem}-*.csv"))) == axes, "telemetry")
    return sorted(path.parent.glob(f"{path.stem}-*.csv"))


def sigterm_both(
    daemon: subprocess.Popen[str],
    emulator: subprocess.Popen[str],
    channel: str,
    candump_log: Path,
    answered: Callable[[list[RxFrame]], bool] = lambda frames: True,
) -> None:
    """SIGTERM to the daemon (it must exit 0), then to the emulator once its stop frames
    are through the bus (``bus_settled``) and, on candump's log, ``answered(frames)``: what
    the drive must have sent in reply before it stops."""
    daemon.send_signal(signal.SIGTERM)
    assert daemon.wait(30) == 0
    bus_settled(channel, candump_log)
    wait_until(lambda: answered(read_can_log(candump_log)), "the drive's answer to the stop")
    emulator.send_signal(signal.SIGTERM)
    emulator.wait(30)


def test_sigkill_of_the_daemon_lets_the_drive_watchdog_zero_the_torque(
    vcan0: str, tmp_path: Path
) -> None:
    truth = tmp_path / "truth.csv"
    daemon = drivectl("run", "--config", CONFIG)
    sigkill_mid_run(daemon, emulate(vcan0, truth, "10", watchdog=[]), tmp_path)
    assert_watchdog_zeroed_the_torque(truth, tmp_path / "emulator.txt")


def assert_watchdog_zeroed_the_torque(truth: Path, emulator_log: Path) -> None:
    """The drive's watchdog (3 periods) zeroed the torque within its timeout plus one
    period of the last torque, and kept it off (from the emulator's ground truth)."""
    rows = list(csv.DictReader(truth.open()))
    torque = [abs(float(r["applied_torque"])) for r in rows]
    tripped = [r["watchdog_tripped"] == "1" for r in rows]
    first_trip = tripped.index(True)
    last_torque = max(k for k in range(first_trip) if torque[k] > 0.05)
    assert first_trip - last_torque <= 4
    assert all(t == 0.0 for t in torque[first_trip:])
    assert "watchdog tripped" in emulator_log.read_text()


@contextmanager
def sniffing(channel: str, log: Path) -> Iterator[None]:
    """candump -L on ``channel`` into ``log`` (a third process on the bus), line-buffered;
    at the end of the block, until it has every frame sent in it (``bus_settled``)."""
    with log.open("w") as out:
        candump = subprocess.Popen(
            ["stdbuf", "-oL", "candump", "-L", channel], stdout=out, stderr=subprocess.STDOUT
        )
    try:
        bus_settled(channel, log)  # it listens
        yield
        bus_settled(channel, log)
    finally:
        candump.terminate()
        candump.wait(10)


def faulty_scenario(tmp_path: Path, faults: str) -> Path:
    path = tmp_path / "scenario.yaml"
    path.write_text((ROOT / SCENARIO).read_text() + f"faults:\n{faults}")
    return path


def run_with_fault(channel: str, tmp_path: Path, faults: str, duration: str) -> list[object]:
    """The daemon against the delay-1 lesson with ``faults``; the frames candump saw."""
    scenario = faulty_scenario(tmp_path, faults)
    args = emulate(channel, tmp_path / "truth.csv", duration)
    args[args.index(SCENARIO)] = str(scenario)
    with (
        sniffing(channel, tmp_path / "candump.log"),
        process(drivectl("run", "--config", CONFIG), tmp_path / "daemon.txt") as daemon,
        process(args, tmp_path / "emulator.txt", stage=True) as emulator,
    ):
        wait_for(tmp_path / "daemon.txt", "warmed up:")
        go(emulator, tmp_path / "emulator.txt")
        assert emulator.wait(float(duration) + 120) == 0
        daemon.send_signal(signal.SIGTERM)
        assert daemon.wait(30) == 0
    return list(read_can_log(tmp_path / "candump.log"))


def first_stop_after(frames: list, t0: float) -> float:  # type: ignore[type-arg]
    """The time of the first zero-torque, enable-off command after ``t0``."""
    drive = DrivectlProfile(LAYOUTS, 1)
    for f in frames:
        if f.can_id == 0x201 and f.timestamp_s > t0:
            cmd = drive.decode_command(f.can_id, f.data)
            if cmd is not None and cmd.torque_nm == 0.0 and not cmd.enable:
                return float(f.timestamp_s)
    pytest.fail(f"no zero-torque command after {t0}")


# what the fault matrix bounds in simulated time (feedback timeout + one period), with
# room for the VM's scheduling (TCG: software emulation) on top
REACTION_S = 0.06 + 0.02
SLACK_S = 0.10


def test_feedback_loss_puts_zero_torque_on_the_bus_within_the_timeout(
    vcan0: str, tmp_path: Path
) -> None:
    frames = run_with_fault(
        vcan0, tmp_path, "  - {kind: stop_publishing, start: 5.0, duration: 30.0}\n", "8"
    )
    log = (tmp_path / "daemon.txt").read_text()
    assert "ADAPTIVE -> SAFE_STOP on feedback_lost" in log
    feedback = [f for f in frames if f.can_id == 0x181]
    # the last frame before the gap: the publishing stops at 5 s for good
    last = feedback[-1].timestamp_s
    reaction = first_stop_after(frames, last) - last
    print(f"feedback loss: zero torque, enable off {reaction * 1e3:.1f} ms after the last frame")
    assert reaction <= REACTION_S + SLACK_S


def test_a_bad_crc_flood_latches_fault_with_zero_torque(vcan0: str, tmp_path: Path) -> None:
    frames = run_with_fault(
        vcan0, tmp_path, "  - {kind: corrupt_crc, start: 5.0, duration: 0.5}\n", "8"
    )
    log = (tmp_path / "daemon.txt").read_text()
    assert "-> FAULT on invalid_flood" in log
    ctl = DrivectlProfile(LAYOUTS, 1)
    bad = [f for f in frames if f.can_id == 0x181 and ctl.decode_feedback(f.can_id, f.data) is None]
    assert len(bad) >= 10  # about 25 corrupted frames in 0.5 s
    stop = first_stop_after(frames, bad[0].timestamp_s)
    reaction = stop - bad[0].timestamp_s
    print(f"bad-CRC flood: zero torque, enable off {reaction * 1e3:.1f} ms after the first")
    assert reaction <= REACTION_S + SLACK_S
    # latched: after the flood the frames are good again, yet every command stays off
    good_again = [f for f in frames if f.can_id == 0x181 and f.timestamp_s > bad[-1].timestamp_s]
    assert len(good_again) > 50
    later = commands([(f.can_id, f.data) for f in frames if f.timestamp_s >= stop])
    assert later and all(c == (0.0, False) for c in later)


def test_withdrawing_enable_ramps_to_standstill_then_torque_off(vcan0: str, tmp_path: Path) -> None:
    config = tmp_path / "drive.yaml"
    text = (ROOT / CONFIG).read_text()
    for old, new in (
        ("enable: on_start ", "enable: on_setpoint "),
        ("  source: profile ", "  source: can "),
        ("dbc: drivectl.dbc ", f"dbc: {ROOT / 'config/drivectl.dbc'} "),
    ):
        assert old in text
        text = text.replace(old, new)
    config.write_text(text)
    truth = tmp_path / "truth.csv"
    host = DrivectlProfile(LAYOUTS, 1)
    phase = {"enable": True, "run": True}

    def send_setpoints() -> None:  # the host (a PLC): 6 rad/s at 50 Hz, enable as asked
        with Transport.open({"interface": "socketcan", "channel": vcan0}, []) as bus:
            while phase["run"]:
                sp = Setpoint(6.0, phase["enable"], False)
                bus.send(host.setpoint_id, host.encode_setpoint(sp))
                time.sleep(0.02)

    sender = threading.Thread(target=send_setpoints, daemon=True)
    telemetry = tmp_path / "telemetry.csv"
    run = drivectl("run", "--config", str(config), "--telemetry", str(telemetry))
    with (
        process(run, tmp_path / "daemon.txt") as daemon,
        process(emulate(vcan0, truth, "12"), tmp_path / "emulator.txt", stage=True) as emulator,
    ):
        wait_for(tmp_path / "daemon.txt", "warmed up:")
        sender.start()
        go(emulator, tmp_path / "emulator.txt")
        wait_for(tmp_path / "daemon.txt", "adaptive loop running")
        wait_until(lambda: up_to_speed(telemetry, 5.5), "the speed up to 6 rad/s")
        phase["enable"] = False
        wait_for(tmp_path / "daemon.txt", "STOPPING -> SAFE_STOP on stopped", 30.0)
        assert emulator.wait(120) == 0
        phase["run"] = False
        sender.join(5)
        daemon.send_signal(signal.SIGTERM)
        assert daemon.wait(30) == 0
    log = (tmp_path / "daemon.txt").read_text()
    assert "ADAPTIVE -> STOPPING on stop" in log
    rows = list(csv.DictReader(truth.open()))
    t = [float(r["time_s"]) for r in rows]
    y = [float(r["velocity"]) for r in rows]
    torque = [float(r["applied_torque"]) for r in rows]
    up = next(k for k in range(len(y)) if y[k] > 5.5)  # it reached the setpoint
    down = next(k for k in range(up, len(y)) if y[k] < 0.5)  # and came down
    start = max(k for k in range(up, down) if y[k] > 5.5)  # where the ramp began
    # the ramp: from about 6 rad/s down at stop_decel (20 rad/s^2, 0.3 s) through the PI,
    # the drive powered and controlled on the way (this motor coasts about as fast, so the
    # PI only takes torque away): not a torque cut at once
    print(f"stop ramp: 5.5 -> 0.5 rad/s in {t[down] - t[start]:.3f} s")
    assert 0.15 <= t[down] - t[start] <= 1.5, (t[start], t[down])
    assert sum(abs(u) > 0.01 for u in torque[start:down]) >= 5
    # then torque off, and it stays off: from a sample within 1.5 s of the ramp's end (in
    # the VM a stall of the daemon there leaves the emulator's last command on until its
    # 1 s watchdog: once CI's run had torque 25 samples after the ramp), to the end
    on = [k for k in range(down, len(torque)) if abs(torque[k]) >= 1e-9]
    off = (on[-1] + 1) if on else down
    print(f"torque off {t[off] - t[down] if off < len(t) else math.inf:.3f} s after the ramp")
    assert off < len(t) - 25 and t[off] - t[down] <= 1.5, (t[down], on[-5:])
