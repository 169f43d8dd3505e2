"""``drivectl run``: the real-time shell around the per-sample controller.

Event-driven per frame: receive -> ``Controller.on_frame`` -> send, then,
in the slack before the next frame, telemetry, the CAN log and the periodic
status line.  After start-up the garbage collector is frozen and disabled;
young generations are collected only right after a send, once a second.
On stop (SIGTERM, SIGINT or the stop event) it sends zero torque with enable
off twice, a sample apart, flushes and returns 0.
"""

from __future__ import annotations

import gc
import logging
import os
import threading
import time
from collections import deque
from dataclasses import dataclass, field

from drivectl import build_kind
from drivectl.build import make_link
from drivectl.config import DriveConfig, bounds_note
from drivectl.protocols.base import Frame, Note
from drivectl.service.controller import Controller, Handled
from drivectl.service.latency import LatencyWindow
from drivectl.service.reference_source import make_reference
from drivectl.service.sdnotify import Notifier, WatchdogPolicy
from drivectl.service.telemetry import Telemetry
from drivectl.service.warm_up import warm_up
from drivectl.transport import BusState, CanLog, RxFrame, Transport

log = logging.getLogger("drivectl.run")

RECV_POLL_S = 0.02  # longest wait before the stop flag is looked at again
MAX_DRAIN = 16  # frames handled back to back before the timeouts are looked at
GC_EVERY_S = 1.0


@dataclass
class RunStats:
    frames_received: int = 0
    samples: int = 0
    frames_sent: int = 0
    # the last hour's status lines at the default log_interval (bounded: a daemon runs for months)
    latency_reports: deque[tuple[int, float, float, float]] = field(
        default_factory=lambda: deque(maxlen=720)
    )


class Daemon:
    def __init__(
        self,
        drive: DriveConfig,
        transport: Transport | None = None,
        stop: threading.Event | None = None,
        notifier: Notifier | None = None,
    ) -> None:
        self.drive = drive
        self.protocol, self.host = make_link(drive)
        reference = make_reference(
            drive.service.reference, drive.sample_time_s, drive.control.input_delay_samples
        )
        self.controller = Controller(drive, self.protocol, self.host, reference)
        self.transport = transport or Transport.open(
            drive.service.can, list(self.controller.receive_ids)
        )
        self.stop = stop or threading.Event()
        self.stats = RunStats()
        self.latency = LatencyWindow()
        self.notifier = notifier or Notifier.from_env()
        self._stall_after_s = _test_stall_after()

    def run(self, duration_s: float | None = None) -> int:
        svc = self.drive.service
        ts = self.drive.sample_time_s
        telemetry = Telemetry(svc.telemetry) if svc.telemetry else None
        can_log = CanLog(svc.can_log, self.transport.name or "can0") if svc.can_log else None
        controller = self.controller
        transport = self.transport
        stats = self.stats
        monotonic = time.monotonic
        p = self.protocol
        log.info(
            "started: bus %s, %s protocol node %d, receives %s, sends %s, Ts %.4g s, "
            "estimator %s, input_delay_samples %d, %s",
            transport.name,
            p.name,
            p.node_id,
            _ids(p.receive_ids),
            _ids(p.send_ids),
            ts,
            self.drive.estimator.kind,
            self.drive.control.input_delay_samples,
            build_kind(),
        )
        note = bounds_note(self.drive)
        if note is not None:
            log.info("%s", note)
        t_warm = time.perf_counter()
        taken = warm_up(self.drive)
        log.info(
            "warmed up: %d samples of the per-sample path in memory in %.0f ms",
            taken,
            (time.perf_counter() - t_warm) * 1e3,
        )
        gc.collect()
        gc.freeze()
        gc.disable()
        start = monotonic()
        next_status = start + svc.log_interval_s
        last_gc = start
        bus_state = transport.state
        notifier = self.notifier
        watchdog = WatchdogPolicy(notifier.watchdog_usec)
        ready_ns = time.clock_gettime_ns(time.CLOCK_MONOTONIC)
        if notifier.ready("waiting for drive feedback"):
            log.info("sd_notify: READY=1 at monotonic %d us", ready_ns // 1000)
        stall_at = None if self._stall_after_s is None else start + self._stall_after_s
        try:
            while not self.stop.is_set():
                now = monotonic()
                if duration_s is not None and now - start >= duration_s:
                    break
                if watchdog.due(now, stats.samples, controller.running):
                    notifier.watchdog()
                frame = transport.recv(RECV_POLL_S)
                drained = 0
                while frame is not None:
                    if stall_at is not None and now >= stall_at:
                        log.warning("test fault: the loop stalls now (DRIVECTL_TEST_FAULT)")
                        while not self.stop.is_set():
                            time.sleep(0.05)
                        return 0
                    self._handle(frame, start, telemetry, can_log)
                    # what queued meanwhile goes first: the feedback timeout below must not
                    # fire on a slow sample while the next one waits in the socket
                    drained += 1
                    frame = transport.recv(0.0) if drained < MAX_DRAIN else None
                now = monotonic()
                # the protocol's clock (heartbeats, bring-up) and the feedback timeout
                self._apply(controller.tick(now - start), now + ts, can_log)
                for request in controller.requests(now - start):  # telemetry reads (RTR)
                    stats.frames_sent += transport.send_remote(*request, now + ts)
                if transport.state != bus_state:
                    bus_state = transport.state
                    log.warning("bus state: %s", bus_state)
                    ok = bus_state == BusState.ACTIVE
                    self._apply(controller.on_bus_state(ok, now - start), now + ts, can_log)
                if telemetry is not None:
                    telemetry.maybe_flush(now)
                if now - last_gc >= GC_EVERY_S:
                    gc.collect(1)
                    last_gc = now
                if now >= next_status:
                    next_status = now + svc.log_interval_s
                    self._status_line(now - start)
        finally:
            notifier.stopping()
            self._shutdown(ts, can_log, start)
            if telemetry is not None:
                telemetry.close()
                log.info("telemetry: %d rows in %s", telemetry.rows_written, telemetry.path)
            if can_log is not None:
                can_log.close()
            gc.enable()
            gc.unfreeze()
        return 0

    def _handle(
        self, frame: RxFrame, start: float, telemetry: Telemetry | None, can_log: CanLog | None
    ) -> None:
        """One received frame: the controller, its frames out at once, then the slack."""
        clock = time.perf_counter
        stats = self.stats
        transport = self.transport
        t_rx = clock()
        stats.frames_received += 1
        if frame.is_error:
            return
        out, sample, notes = self.controller.on_frame(
            frame.can_id, frame.data, time.monotonic() - start
        )
        deadline = time.monotonic() + self.drive.sample_time_s
        for can_id, data in out:
            stats.frames_sent += transport.send(can_id, data, deadline)
        latency_us = (clock() - t_rx) * 1e6
        # the slack: everything below is off the receive-to-send path
        if sample is not None:
            stats.samples += 1
            self.latency.add(latency_us)
            if telemetry is not None:
                telemetry.add(sample, latency_us)
        if can_log is not None:
            can_log.write(frame.can_id, frame.data, frame.timestamp_s, True)
            for can_id, data in out:
                can_log.write(can_id, data, time.time(), False)
        if notes:
            _log_notes(notes)

    def _apply(self, handled: Handled, deadline: float, can_log: CanLog | None) -> None:
        """Off the per-sample path (a timeout, the protocol's own clock): send, then log."""
        self._send(handled.frames, deadline, can_log)
        if handled.notes:
            _log_notes(handled.notes)

    def _send(self, frames: list[Frame], deadline: float, can_log: CanLog | None) -> None:
        for can_id, data in frames:
            self.stats.frames_sent += self.transport.send(can_id, data, deadline)
            if can_log is not None:
                can_log.write(can_id, data, time.time(), False)

    def _status_line(self, elapsed_s: float) -> None:
        n, p50, p99, peak = self.latency.summary()
        self.stats.latency_reports.append((n, p50, p99, peak))
        est = self.controller.loop.estimator
        rejected = sum(self.protocol.rejected().values()) + sum(self.host.rejected().values())
        state = "running" if self.controller.running else "waiting for the drive"
        self.notifier.status(
            f"{state}, {n / self.drive.service.log_interval_s:.1f} samples/s, "
            f"bus {self.transport.state}"
        )
        readings = self.controller.readings
        drive = "".join(f", {k} {v:.4g}" for k, v in readings.items())
        log.info(
            "status: %s, %d samples (%.1f/s), latency p50 %.0f us p99 %.0f us max %.0f us, "
            "a %.5f b %.5f d %.5f, rejected frames %d, send failures %d, bus %s%s",
            "running" if self.controller.running else "waiting",
            self.stats.samples,
            n / self.drive.service.log_interval_s,
            p50,
            p99,
            peak,
            est.a,
            est.b,
            est.d,
            rejected,
            self.transport.send_failures,
            self.transport.state,
            drive,
        )

    def _shutdown(self, ts: float, can_log: CanLog | None, start: float) -> None:
        """Zero torque and the drive disabled (the protocol's frames), twice a sample apart."""
        for i in range(2):
            now = time.monotonic()
            self._send(list(self.controller.stop_frames(now - start)), now + ts, can_log)
            if i == 0:
                time.sleep(ts)
        log.info("stopped: zero torque, drive disabled (sent twice)")


def _log_notes(notes: list[Note]) -> None:
    """One line per note, at its severity."""
    for note in notes:
        log.log(note.severity, "%s", note.text)


def _ids(ids: tuple[int, ...]) -> str:
    return ", ".join(f"0x{i:03X}" for i in ids)


def _test_stall_after() -> float | None:
    """A test-only fault switch: DRIVECTL_TEST_FAULT=stall-after:SECONDS stalls the loop."""
    fault = os.environ.get("DRIVECTL_TEST_FAULT", "")
    if fault.startswith("stall-after:"):
        return float(fault.split(":", 1)[1])
    return None


def run_daemon(drive: DriveConfig, duration_s: float | None = None) -> int:
    """The CLI's entry: SIGTERM and SIGINT set the stop flag."""
    import signal

    stop = threading.Event()

    def on_signal(signum: int, frame: object) -> None:
        log.info("signal %s: stopping", signal.Signals(signum).name)
        stop.set()

    daemon = Daemon(drive, stop=stop)
    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    try:
        return daemon.run(duration_s)
    finally:
        daemon.transport.close()
