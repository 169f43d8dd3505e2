"""``drivectl monitor``: the model from frames (the daemon's and the drive's, each decoded by
its own profile), and the textual app headless (its own test harness, ``run_test``)
against a daemon and the emulator over the virtual bus: the screen shows the state
changes a scripted drive fault causes, and ``f`` freezes it."""

from __future__ import annotations

import asyncio
import dataclasses
import threading
from pathlib import Path

import pytest
from textual.widgets import Static

from drivectl.build import make_emulator, make_link
from drivectl.cli import _with_wire
from drivectl.codec import ControllerStatus
from drivectl.config import FaultSpec, MachineConfig, load_drive_config, load_scenario
from drivectl.emulator.runner import run_emulator
from drivectl.monitor_app import MonitorApp, read_bus
from drivectl.monitor_model import Watch
from drivectl.service.daemon import Daemon
from drivectl.transport import Transport, unique_virtual_channel

ROOT = Path(__file__).resolve().parents[1]
DRIVE = load_drive_config(ROOT / "config/drive.yaml")
LESSON = load_scenario(ROOT / "config/scenarios/lesson.yaml")


def test_the_model_reads_each_profiles_frames_and_the_daemons_status() -> None:
    for drive in (DRIVE, _with_wire(DRIVE, "odrive", "0.6", 0)):
        machine = MachineConfig(drive.source, (drive,))
        watch = Watch(machine)
        emulator = make_emulator(LESSON, drive, start_enabled=True)
        protocol, host = make_link(drive)  # the daemon's side, to make its frames
        for k in range(10):
            for can_id, data in emulator.publish():
                watch.on_frame(can_id, data, k * 0.02)
            watch.on_frame(*protocol.torque(0.75), k * 0.02 + 0.001)
            published = emulator.y_meas  # what this sample's frame carried
            emulator.advance()
        status = ControllerStatus(4, 5, 0.93, 0.48, -0.04, False, True, False, False)
        watch.on_frame(*host.status(status), 0.3)
        (a,) = watch.snapshot(0.3).axes
        assert a.state == "SAFE_STOP" and a.fault == "DRIVE", drive.service.wire.profile
        assert a.speed_rad_s == pytest.approx(published, abs=1e-3)
        assert a.torque_nm == pytest.approx(0.75, abs=1e-4)
        assert a.estimates == pytest.approx((0.93, 0.48, -0.04), abs=1e-4)
        assert a.flags == "frozen"
        assert a.rates_hz["command"] == 10 and a.rates_hz["status"] == 1
        assert a.transitions == ("0.300 s SAFE_STOP (DRIVE)",)  # since the first frame
    # a frame that fails its checks: counted by message and reason
    watch = Watch(MachineConfig(DRIVE.source, (DRIVE,)))
    watch.on_frame(0x181, bytes(7), 0.0)
    assert watch.snapshot(0.0).axes[0].rejected == {"DriveFeedback.wrong_dlc": 1}


def test_the_screen_shows_a_scripted_fault_and_f_freezes_it() -> None:
    channel = unique_virtual_channel("monitor")
    drive = dataclasses.replace(
        DRIVE,
        service=dataclasses.replace(
            DRIVE.service, can={"interface": "virtual", "channel": channel}
        ),
    )
    scenario = dataclasses.replace(
        LESSON, faults=(FaultSpec("drive_fault", 2.5, 0.5),), duration_s=6.0
    )
    machine = MachineConfig(drive.source, (drive,))
    watch = Watch(machine)
    lock = threading.Lock()
    stop = threading.Event()
    listener = Transport.virtual(channel, watch.ids)
    reader = threading.Thread(target=read_bus, args=(listener, watch, lock, stop), daemon=True)
    emu_bus = Transport.virtual(channel, [0x201])
    daemon = Daemon(drive)
    running = threading.Thread(target=daemon.run, daemon=True)
    emulation = threading.Thread(
        target=run_emulator,
        args=(scenario, emu_bus, make_emulator(scenario, drive)),
        kwargs={"duration_s": 6.0},
        daemon=True,
    )
    screens: list[str] = []

    async def watch_screen() -> tuple[str, str, str]:
        app = MonitorApp(watch, lock, refresh_s=0.1)
        async with app.run_test(size=(110, 30)) as pilot:
            text = ""
            for _ in range(150):  # up to 15 s
                await pilot.pause(0.1)
                text = str(app.query_one("#axis-0", Static).content)
                screens.append(text)
                if "SAFE_STOP" in text:
                    break
            await pilot.press("f")
            await pilot.pause(0.1)
            frozen = str(app.query_one("#axis-0", Static).content)
            await pilot.pause(0.6)  # frames keep coming: the frozen view stays
            later = str(app.query_one("#axis-0", Static).content)
            assert app.sub_title.startswith("FROZEN")
            return text, frozen, later

    reader.start()
    running.start()
    emulation.start()
    try:
        text, frozen, later = asyncio.run(watch_screen())
    finally:
        stop.set()
        daemon.stop.set()
        running.join(5.0)
        emulation.join(10.0)
        reader.join(2.0)
        listener.close()
        emu_bus.close()
        daemon.transport.close()
    assert any("supervisor ADAPTIVE" in s for s in screens)  # before the fault
    assert "supervisor SAFE_STOP (fault DRIVE)" in text
    assert "ADAPTIVE (NONE)" in text and "SAFE_STOP (DRIVE)" in text  # the changes seen
    assert "drive: faulted" in text
    assert frozen == later
    assert daemon.stats.frames_received > 0 and watch.frames > 100
