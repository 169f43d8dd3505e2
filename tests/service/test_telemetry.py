"""The telemetry CSV: one row per sample, formatted at flush, as the csv module writes it."""

from __future__ import annotations

import csv
import math
from pathlib import Path

from drivectl.core.loop import StepResult
from drivectl.service.controller import Sample
from drivectl.service.telemetry import COLUMNS, Telemetry


def sample(k: int, eps: float) -> Sample:
    result = StepResult(
        command=0.25,
        unshaped=0.3,
        applied=0.25,
        prediction_error=eps,
        adapted=True,
        saturated=False,
        a_hat=0.9,
        b_hat=0.48,
        d_hat=-0.04,
        reference_model=5.0 + k,
    )
    return Sample(k, k * 0.02, 6.0, 5.9876543, result, 0.25, 1, 0, 4, 0.0123)


def test_rows_are_written_at_flush_with_the_columns_formats(tmp_path: Path) -> None:
    path = tmp_path / "t.csv"
    tel = Telemetry(path)
    tel.add(sample(0, 0.001234567), 41.26)
    tel.add(sample(1, math.nan), 7.0)
    assert tel.rows_written == 0  # kept until the flush
    tel.close()
    assert tel.rows_written == 2
    rows = list(csv.reader(path.open(newline="")))
    assert rows[0] == list(COLUMNS)
    assert rows[1] == [
        "0.000000", "6", "5.98765", "5", "0.25", "0.25", "0.9", "0.48", "-0.04",
        "0.00123457", "0", "1", "1", "0", "4", "0.0123", "41.3",
    ]  # fmt: skip
    assert rows[2][0] == "0.020000" and rows[2][9] == "nan"
    assert path.read_bytes().count(b"\r\n") == 3  # the csv module's line ends
