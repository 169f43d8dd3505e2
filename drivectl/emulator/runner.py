"""``drivectl emulate``: the emulated drive in real time on a CAN bus.

The drive's frames of sample k (``publish()``) go out every sample period on an
absolute-deadline timer (t_k = t_0 + k Ts, so no drift accumulates from sleeping);
between deadlines it receives frames and hands them to the emulated drive with their
arrival time.  The drive model is the protocol's (``build.make_emulator``).  The
ground truth goes to a CSV as it comes (``--truth``).
"""

from __future__ import annotations

import csv
import logging
import sys
import threading
import time
from pathlib import Path
from typing import TextIO

from drivectl.config import Scenario
from drivectl.emulator.motor import EmulatedDrive, Truth
from drivectl.transport import Transport

log = logging.getLogger("drivectl.emulate")

TRUTH_COLUMNS = (
    "time_s",
    "velocity",
    "velocity_measured",
    "applied_torque",
    "a_true",
    "b_true",
    "d_true",
    "enabled",
    "watchdog_tripped",
)


class TruthWriter:
    """The ground truth CSV, a row per sample as it comes (nothing kept in memory)."""

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self._file: TextIO = path.open("w", newline="", encoding="utf-8")
        self._writer = csv.writer(self._file)
        self._writer.writerow(TRUTH_COLUMNS)
        self.rows = 0

    def add(self, r: Truth) -> None:
        self._writer.writerow(
            (
                f"{r.time_s:.6f}",
                f"{r.velocity:.8g}",
                f"{r.velocity_measured:.8g}",
                f"{r.applied_torque:.8g}",
                f"{r.plant.a:.10g}",
                f"{r.plant.b:.10g}",
                f"{r.plant.d:.10g}",
                int(r.enabled),
                int(r.watchdog_tripped),
            )
        )
        self.rows += 1

    def close(self) -> None:
        self._file.close()


def _publish(transport: Transport, emulator: EmulatedDrive) -> None:
    for can_id, data in emulator.publish():
        transport.send(can_id, data)


def run_emulator(
    scenario: Scenario,
    transport: Transport,
    emulator: EmulatedDrive,
    *,
    truth_path: Path | None = None,
    duration_s: float | None = None,
    forever: bool = False,
    stop: threading.Event | None = None,
) -> EmulatedDrive:
    ts = scenario.sample_time_s
    n_samples = round((duration_s if duration_s is not None else scenario.duration_s) / ts)
    if forever:
        n_samples = sys.maxsize  # until stopped; the last plant segment holds
    stop = stop or threading.Event()
    length = "until stopped" if forever else f"{n_samples} samples"
    log.info(
        "emulating %s on %s: %s node %d, latch %s (input delay %d), Ts %.4g s, %s",
        scenario.name,
        transport.name,
        type(emulator).__name__,
        emulator.node_id,
        emulator.latch,
        emulator.input_delay_samples,
        ts,
        length,
    )
    monotonic = time.monotonic
    t0 = monotonic()
    overruns = 0
    truth = TruthWriter(truth_path) if truth_path is not None else None
    try:
        _publish(transport, emulator)
        k = -1
        while (k := k + 1) < n_samples:
            deadline = t0 + (k + 1) * ts
            while not stop.is_set():
                remaining = deadline - monotonic()
                if remaining <= 0.0:
                    break
                frame = transport.recv(remaining)
                if frame is not None and not frame.is_error:
                    emulator.on_frame(frame.can_id, frame.data, monotonic() - t0, frame.is_remote)
            if stop.is_set():
                break
            if monotonic() - deadline > ts:
                overruns += 1
            row = emulator.advance()
            if truth is not None:
                truth.add(row)
            _publish(transport, emulator)
    finally:
        if truth is not None:
            truth.close()
    log.info(
        "emulation ended after %d samples: %d late deadlines, %d commands rejected, watchdog %s",
        emulator.k,
        overruns,
        emulator.commands_rejected,
        "tripped" if emulator.tripped else "ok",
    )
    if truth is not None:
        log.info("ground truth: %d rows in %s", truth.rows, truth.path)
    return emulator
