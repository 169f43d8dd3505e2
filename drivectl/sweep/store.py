"""A sweep's rows on disk, appended as they arrive, and what a rerun finds done.

``OUT/runs.parquet/`` is a Parquet dataset: a part file per flush (written beside and
renamed, so a part is whole or absent), which pyarrow, pandas, polars and DuckDB read as
one table; with ``--format csv``, ``OUT/runs.csv`` gets the rows appended (a line cut by
a crash is dropped when the sweep resumes).  ``OUT/sweep.json`` names the spec and its
fingerprint: a rerun with the same spec skips the run ids that have a row (ok or failed),
one with another spec is refused.
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

from drivectl.errors import SweepError
from drivectl.sweep.population import Choice
from drivectl.sweep.spec import SweepSpec
from drivectl.sweep.worker import FIGURES, Row

FORMATS = ("parquet", "csv")
FLUSH_ROWS = 500  # rows held before they are written ...
FLUSH_S = 5.0  # ... or seconds since the last write


def schema(spec: SweepSpec) -> pa.Schema:
    fields = [
        ("run_id", pa.string()),
        ("variant", pa.int64()),
        ("config", pa.string()),
        ("scenario", pa.string()),
        ("draw", pa.int64()),
        ("seed", pa.int64()),
    ]
    fields += [(key, pa.string()) for key in spec.grid_keys]
    for change, dist in zip(spec.changes, spec.distributions, strict=True):
        numeric = not isinstance(dist, Choice) or all(
            isinstance(v, int | float) and not isinstance(v, bool) for v in dist.values
        )
        fields.append((change.column, pa.float64() if numeric else pa.string()))
    fields += [(f, pa.string() if f == "worst_state" else pa.float64()) for f in FIGURES]
    fields += [("status", pa.string()), ("error", pa.string())]
    return pa.schema(fields)


class Store:
    def __init__(self, out: Path, spec: SweepSpec, fmt: str = "parquet") -> None:
        if fmt not in FORMATS:
            raise ValueError(f"format must be one of {FORMATS}, got {fmt!r}")
        self.out = out
        self.format = fmt
        self.schema = schema(spec)
        self._rows: list[Row] = []
        self._last_write = time.monotonic()
        out.mkdir(parents=True, exist_ok=True)
        meta = out / "sweep.json"
        mine = {"spec": spec.source, "name": spec.name, "fingerprint": spec.fingerprint}
        if meta.exists():
            theirs = json.loads(meta.read_text(encoding="utf-8"))
            if theirs.get("fingerprint") != spec.fingerprint or theirs.get("format") != fmt:
                raise SweepError(
                    f"{out}: expected the runs of {spec.source} ({spec.fingerprint}, {fmt}), "
                    f"got those of {theirs.get('spec')} ({theirs.get('fingerprint')}, "
                    f"{theirs.get('format')}): another --out, or remove it"
                )
        else:
            meta.write_text(json.dumps({**mine, "format": fmt}, indent=2) + "\n", "utf-8")
        self._parts = out / "runs.parquet"
        self._csv = out / "runs.csv"
        if fmt == "csv":
            self._mend_csv()
        self.done: set[str] = set(self.table().column("run_id").to_pylist())

    @property
    def path(self) -> Path:
        return self._parts if self.format == "parquet" else self._csv

    def add(self, rows: list[Row]) -> None:
        self._rows += rows
        if len(self._rows) >= FLUSH_ROWS or time.monotonic() - self._last_write >= FLUSH_S:
            self.flush()

    def flush(self) -> None:
        self._last_write = time.monotonic()
        if not self._rows:
            return
        table = pa.Table.from_pylist(self._rows, schema=self.schema)
        self.done.update(r["run_id"] for r in self._rows)
        self._rows = []
        if self.format == "parquet":
            self._parts.mkdir(exist_ok=True)
            n = len(list(self._parts.glob("part-*.parquet")))
            part = self._parts / f"part-{n:05d}.parquet"
            pq.write_table(table, part.with_suffix(".tmp"))
            os.replace(part.with_suffix(".tmp"), part)
            return
        header = not self._csv.exists()
        with self._csv.open("ab") as out:
            pacsv.write_csv(table, out, pacsv.WriteOptions(include_header=header))

    def table(self) -> pa.Table:
        """Every row written, in run-id order."""
        tables = []
        if self.format == "parquet" and self._parts.exists():
            tables = [pq.read_table(p) for p in sorted(self._parts.glob("part-*.parquet"))]
        elif self.format == "csv" and self._csv.exists():
            options = pacsv.ConvertOptions(column_types=self.schema, strings_can_be_null=False)
            tables = [pacsv.read_csv(self._csv, convert_options=options)]
        if not tables:
            return self.schema.empty_table()
        table = pa.concat_tables([t.select(self.schema.names).cast(self.schema) for t in tables])
        for i, field in enumerate(self.schema):  # (a CSV holds a nan as an empty cell)
            if pa.types.is_floating(field.type):
                table = table.set_column(i, field, pc.fill_null(table.column(i), math.nan))
        return table.sort_by("run_id")

    def _mend_csv(self) -> None:
        """Drop a last line a crash cut short (every whole row ends with a newline)."""
        if not self._csv.exists():
            return
        data = self._csv.read_bytes()
        if data and not data.endswith(b"\n"):
            self._csv.write_bytes(data[: data.rfind(b"\n") + 1])
