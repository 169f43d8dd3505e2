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


# one row: the CSV line the csv module wrote (its \r\n), formatted in one step at flush
ROW = "%.6f,%.6g,%.6g,%.6g,%.6g,%.6g,%.8g,%.8g,%.8g,%.6g,%d,%d,%d,%d,%d,%.6g,%.1f\r\n"


class Telemetry:
    """A row per sample: ``add`` keeps the numbers (the sample's slack), ``flush`` formats
    and writes the rows (once a second, off the per-sample path): a row costs about a
    third of the loop's sample (``tools/bench_loop.py``)."""

    def __init__(self, path: Path, flush_every_s: float = 1.0) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self._file: TextIO = path.open("w", newline="", encoding="utf-8")
        csv.writer(self._file).writerow(COLUMNS)
        self._rows: list[tuple[float | int, ...]] = []
        self._flush_every_s = flush_every_s
        self._last_flush_s = -math.inf
        self.rows_written = 0
        self.path = path

    def add(self, sample: Sample, latency_us: float) -> None:
        r = sample.result
        self._rows.append(
            (
                sample.time_s,
                sample.reference,
                sample.velocity_measured,
                r.reference_model,
                sample.command,
                r.applied,
                r.a_hat,
                r.b_hat,
                r.d_hat,
                r.prediction_error,
                r.saturated,
                r.adapted,
                sample.state,
                sample.fault_code,
                sample.monitors,
                sample.excitation,
                latency_us,
            )
        )

    def maybe_flush(self, now_s: float) -> None:
        if now_s - self._last_flush_s >= self._flush_every_s:
            self.flush(now_s)

    def flush(self, now_s: float = 0.0) -> None:
        rows = self._rows
        self._file.write("".join([ROW % row for row in rows]))
        self.rows_written += len(rows)
        rows.clear()
        self._file.flush()
        self._last_flush_s = now_s

    def close(self) -> None:
        self.flush()
        self._file.close()
