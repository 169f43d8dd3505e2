"""The README's picture of ``drivectl monitor``: the daemon and the emulated drive over a
virtual bus (the lesson, a drive fault at 4 s), the monitor headless (textual's run_test),
its screen saved as SVG and printed as text when the fault has shown.

    .venv/bin/python tools/monitor_screenshot.py docs/monitor.svg
"""

from __future__ import annotations

import asyncio
import dataclasses
import sys
import threading
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from textual.widgets import Static  # noqa: E402

from drivectl.build import make_emulator  # noqa: E402
from drivectl.config import (  # noqa: E402
    FaultSpec,
    MachineConfig,
    load_drive_config,
    load_scenario,
)
from drivectl.emulator.runner import run_emulator  # noqa: E402
from drivectl.monitor_app import MonitorApp, read_bus  # noqa: E402
from drivectl.monitor_model import Watch  # noqa: E402
from drivectl.service.daemon import Daemon  # noqa: E402
from drivectl.transport import Transport  # noqa: E402


def main() -> None:
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "monitor.svg")
    channel = "can0"
    drive = load_drive_config(ROOT / "config/drive.yaml")
    service = dataclasses.replace(drive.service, can={"interface": "virtual", "channel": channel})
    drive = dataclasses.replace(drive, service=service)
    lesson = load_scenario(ROOT / "config/scenarios/lesson.yaml")
    scenario = dataclasses.replace(lesson, faults=(FaultSpec("drive_fault", 4.0, 0.5),))
    watch = Watch(MachineConfig(drive.source, (drive,)))
    lock = threading.Lock()
    stop = threading.Event()
    listener = Transport.virtual(channel, watch.ids)
    emu_bus = Transport.virtual(channel, [0x201])
    daemon = Daemon(drive)
    threads = [
        threading.Thread(target=read_bus, args=(listener, watch, lock, stop), daemon=True),
        threading.Thread(target=daemon.run, daemon=True),
        threading.Thread(
            target=run_emulator,
            args=(scenario, emu_bus, make_emulator(scenario, drive)),
            kwargs={"duration_s": 8.0},
            daemon=True,
        ),
    ]

    async def shoot() -> str:
        app = MonitorApp(watch, lock, refresh_s=0.1)
        async with app.run_test(size=(120, 16)) as pilot:
            text = ""
            for _ in range(200):
                await pilot.pause(0.1)
                text = str(app.query_one("#axis-0", Static).content)
                if "SAFE_STOP" in text:
                    break
            await pilot.pause(0.5)
            app.save_screenshot(str(out))
            return str(app.query_one("#axis-0", Static).content)

    for t in threads:
        t.start()
    try:
        print(asyncio.run(shoot()))
    finally:
        stop.set()
        daemon.stop.set()
        for t in threads:
            t.join(10.0)
        listener.close()
        emu_bus.close()
        daemon.transport.close()
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
