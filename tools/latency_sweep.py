"""How a drive that applies each command on receipt tracks as the daemon's latency grows.

    .venv/bin/python tools/latency_sweep.py [--config config/drive.yaml] [--profile odrive]

The lesson scenario (12 s, RMS from 3 s) through the simulator, the controller's frames
reaching the drive ``latency`` after the feedback they answer: the part of each period the
new torque does not act over (README, "Using an ODrive").
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from drivectl.cli import _with_wire  # noqa: E402
from drivectl.config import load_drive_config, load_scenario  # noqa: E402
from drivectl.sim import simulate  # noqa: E402

LATENCIES_MS = (0.0, 0.1, 0.5, 2.0, 4.0, 8.0, 12.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default=str(ROOT / "config/drive.yaml"))
    parser.add_argument("--profile", default="odrive")
    args = parser.parse_args()
    drive = _with_wire(load_drive_config(args.config), args.profile, None, None)
    lesson = load_scenario(ROOT / "config/scenarios/lesson.yaml")
    scenario = dataclasses.replace(lesson, duration_s=12.0, settle_time_s=3.0)
    print(f"{drive.service.wire.profile} drive, lesson 12 s at {drive.sample_time_s * 1e3:g} ms")
    for ms in LATENCIES_MS:
        rms = simulate(scenario, drive, latency_s=ms / 1e3).summary["rms_tracking_error"]
        print(f"latency {ms:5.1f} ms   tracking {rms:.4f} rad/s RMS")


if __name__ == "__main__":
    main()
