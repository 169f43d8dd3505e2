"""Rows appended as they come and read back whole (drivectl/sweep/store.py)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from drivectl.errors import SweepError
from drivectl.sweep.execute import lost
from drivectl.sweep.spec import load_spec
from drivectl.sweep.store import Store

from .conftest import canonical, spec_document, write_spec


def made_rows(small_spec: Path) -> list[dict[str, object]]:
    """Rows of the plan's first runs, as a batch lost with its worker gives them (nan
    figures, an error text), some with figures filled in."""
    tasks = load_spec(small_spec).tasks()[:6]
    rows = lost(tasks, 'lost with its worker: BrokenProcessPool: a, "quoted"\nline')
    for k, row in enumerate(rows[:3]):
        row.update(
            rms_tracking_error=0.1 * k + 1 / 3, worst_state="FALLBACK", status="ok", error=""
        )
    return rows


@pytest.mark.parametrize("fmt", ["parquet", "csv"])
def test_rows_written_come_back_the_same_and_a_new_store_knows_them(
    small_spec: Path, tmp_path: Path, fmt: str
) -> None:
    spec = load_spec(small_spec)
    rows = made_rows(small_spec)
    store = Store(tmp_path / "out", spec, fmt)
    store.add(rows[:4])
    store.flush()
    store.add(rows[4:])
    store.flush()
    again = Store(tmp_path / "out", spec, fmt)
    assert again.done == {r["run_id"] for r in rows}
    back = again.table().to_pylist()
    assert canonical(back) == canonical(rows)
    assert math.isnan(back[5]["rms_tracking_error"]) and back[0]["error"] == ""
    if fmt == "parquet":
        assert len(list((tmp_path / "out/runs.parquet").glob("part-*.parquet"))) == 2


def test_a_csv_line_cut_short_by_a_crash_is_dropped(small_spec: Path, tmp_path: Path) -> None:
    spec = load_spec(small_spec)
    rows = made_rows(small_spec)
    store = Store(tmp_path / "out", spec, "csv")
    store.add(rows)
    store.flush()
    path = tmp_path / "out/runs.csv"
    path.write_bytes(path.read_bytes()[:-20])  # the last row cut
    again = Store(tmp_path / "out", spec, "csv")
    assert again.done == {r["run_id"] for r in rows[:-1]}


def test_an_output_of_another_spec_is_refused(small_spec: Path, tmp_path: Path) -> None:
    Store(tmp_path / "out", load_spec(small_spec), "parquet")
    other = load_spec(write_spec(tmp_path, spec_document(draws=5), "other.yaml"))
    with pytest.raises(SweepError) as caught:
        Store(tmp_path / "out", other, "parquet")
    assert "\n" not in str(caught.value) and "another --out" in str(caught.value)
    with pytest.raises(SweepError):
        Store(tmp_path / "out", load_spec(small_spec), "csv")
