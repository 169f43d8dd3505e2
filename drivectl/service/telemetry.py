"""Telemetry CSV, buffered; flushed at least every second and at exit."""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import TextIO

from drivectl.service.controller import Sample

COLUMNS = (
    "time_s",
    "reference",
    "velocity_measured",
    "reference_model",
    "control",
    "applied_control",
    "a_hat",
    "b_hat",
    "d_hat",
    "prediction_error",
    "saturated",
    "adapted",
    "state",
    "fault_code",
    "monitors",
    "excitation",
    "latency_us",
)


class Telemetry:
    def __init__(self, path: Path, flush_every_s: float = 1.0) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self._file: TextIO = path.open("w", newline="", encoding="utf-8")
        self._writer = csv.writer(self._file)
        self._writer.writerow(COLUMNS)
        self._rows: list[tuple[object, ...]] = []
        self._flush_every_s = flush_every_s
        self._last_flush_s = -math.inf
        self.rows_written = 0
        self.path = path

    def add(self, sample: Sample, latency_us: float) -> None:
        r = sample.result
        self._rows.append(
            (
                f"{sample.time_s:.6f}",
                f"{sample.reference:.6g}",
                f"{sample.velocity_measured:.6g}",
                f"{r.reference_model:.6g}",
                f"{sample.command:.6g}",
                f"{r.applied:.6g}",
                f"{r.a_hat:.8g}",
                f"{r.b_hat:.8g}",
                f"{r.d_hat:.8g}",
                f"{r.prediction_error:.6g}",
                int(r.saturated),
                int(r.adapted),
                sample.state,
                sample.fault_code,
                sample.monitors,
                f"{sample.excitation:.6g}",
                f"{latency_us:.1f}",
            )
        )

    def maybe_flush(self, now_s: float) -> None:
        if now_s - self._last_flush_s >= self._flush_every_s:
            self.flush(now_s)

    def flush(self, now_s: float = 0.0) -> None:
        self._writer.writerows(self._rows)
        self.rows_written += len(self._rows)
        self._rows.clear()
        self._file.flush()
        self._last_flush_s = now_s

    def close(self) -> None:
        self.flush()
        self._file.close()
