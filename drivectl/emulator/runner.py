"""``drivectl emulate``: the emulated drives in real time on a CAN bus.

Each drive's frames of sample k (``publish()``) go out every sample period on an
absolute-deadline timer (t_k = t_0 + k Ts, so no drift accumulates from sleeping; several
drives, each at its own Ts, on one clock); between deadlines it receives frames and hands
each to the drive its id names, with its arrival time.  The drive model is the
protocol's (``build.make_emulator``).  The ground truth goes to a CSV as it comes
(``--truth``).
"""

from __future__ import annotations

import csv
import heapq
import logging
import sys
import threading
import time
from collections.abc import Sequence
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


def _on_sync(
    emulator: EmulatedDrive,
    data: bytes,
    t: float,
    transport: Transport,
    truth: TruthWriter | None,
    synced: bool,
) -> None:
    """A SYNC to a drive the master clocks: the motor integrated from the last SYNC (none
    before the first: ``synced``), the SYNC handled, the sample sent."""
    sync_id = emulator.sync_id
    if sync_id is None:
        return
    if synced:
        row = emulator.advance()
        if truth is not None:
            truth.add(row)
    emulator.on_frame(sync_id, data, t)
    _publish(transport, emulator)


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
    """One drive (``run_emulators`` with one)."""
    run_emulators(
        ((scenario, emulator),),
        transport,
        truth_paths=(truth_path,),
        duration_s=duration_s,
        forever=forever,
        stop=stop,
    )
    return emulator


def run_emulators(
    drives: Sequence[tuple[Scenario, EmulatedDrive]],
    transport: Transport,
    *,
    truth_paths: Sequence[Path | None] | None = None,
    duration_s: float | None = None,
    forever: bool = False,
    stop: threading.Event | None = None,
) -> None:
    """Every drive on one bus and one absolute clock: drive i's deadlines are
    t_0 + k Ts_i; between deadlines the frames received go to the drive their id names."""
    stop = stop or threading.Event()
    route: dict[int, EmulatedDrive] = {}
    limits = []
    for scenario, emulator in drives:
        ts = scenario.sample_time_s
        n = round((duration_s if duration_s is not None else scenario.duration_s) / ts)
        limits.append(sys.maxsize if forever else n)  # forever: the last plant segment holds
        route.update((can_id, emulator) for can_id in emulator.receive_ids)
        log.info(
            "emulating %s on %s: %s node %d, latch %s (input delay %d), Ts %.4g s, %s",
            scenario.name,
            transport.name,
            type(emulator).__name__,
            emulator.node_id,
            emulator.latch,
            emulator.input_delay_samples,
            ts,
            "until stopped" if forever else f"{n} samples",
        )
    paths = list(truth_paths) if truth_paths is not None else [None] * len(drives)
    truths = [TruthWriter(path) if path is not None else None for path in paths]
    monotonic = time.monotonic
    overruns = [0] * len(drives)
    index = {id(emulator): i for i, (_, emulator) in enumerate(drives)}
    synced = [False] * len(drives)  # a drive the master clocks has had its first SYNC
    # each drive's next deadline: (seconds since t_0, drive, k)
    deadlines = [(sc.sample_time_s, i, 0) for i, (sc, _) in enumerate(drives) if limits[i] > 0]
    heapq.heapify(deadlines)
    t0 = monotonic()
    try:
        for _, emulator in drives:
            _publish(transport, emulator)
        while deadlines and not stop.is_set():
            due_s, i, k = deadlines[0]
            deadline = t0 + due_s
            remaining = deadline - monotonic()
            if remaining > 0.0:
                frame = transport.recv(remaining)
                if frame is not None and not frame.is_error:
                    target = route.get(frame.can_id)
                    if target is not None:
                        t = monotonic() - t0
                        if frame.can_id == target.sync_id:
                            j = index[id(target)]
                            _on_sync(target, frame.data, t, transport, truths[j], synced[j])
                            synced[j] = True
                        else:
                            target.on_frame(frame.can_id, frame.data, t, frame.is_remote)
                continue
            heapq.heappop(deadlines)
            scenario, emulator = drives[i]
            ts = scenario.sample_time_s
            if emulator.sync_id is not None:  # its samples are the SYNCs: its own clock here
                for can_id, data in emulator.on_clock(due_s):
                    transport.send(can_id, data)
                if k + 1 < limits[i]:
                    heapq.heappush(deadlines, ((k + 2) * ts, i, k + 1))
                continue
            if monotonic() - deadline > ts:
                overruns[i] += 1
            row = emulator.advance()
            writer = truths[i]
            if writer is not None:
                writer.add(row)
            _publish(transport, emulator)
            if k + 1 < limits[i]:
                heapq.heappush(deadlines, ((k + 2) * ts, i, k + 1))
    finally:
        for writer in truths:
            if writer is not None:
                writer.close()
    for (scenario, emulator), late, writer in zip(drives, overruns, truths, strict=True):
        log.info(
            "emulation of %s ended after %d samples: %d late deadlines, %d commands rejected, "
            "%d samples without a command, watchdog %s",
            scenario.name,
            emulator.k,
            late,
            emulator.commands_rejected,
            emulator.commands_missed,
            "tripped" if emulator.tripped else "ok",
        )
        if writer is not None:
            log.info("ground truth: %d rows in %s", writer.rows, writer.path)
