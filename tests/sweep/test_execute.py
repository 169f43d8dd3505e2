"""The local pool and a real Dask cluster give the same table (drivectl/sweep/execute.py),
and a run that raises is a failed row."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from drivectl.sweep import worker
from drivectl.sweep.execute import DaskCluster, LocalPool, batches_of
from drivectl.sweep.runner import run_sweep
from drivectl.sweep.spec import load_spec
from drivectl.sweep.store import Store

from .conftest import canonical, spec_document, write_spec


def sweep_with(spec_path: Path, out: Path, executor: Any, workers: int) -> list[dict[str, Any]]:
    spec = load_spec(spec_path)
    store = Store(out, spec)
    try:
        outcome = run_sweep(spec, store, executor, workers)
    finally:
        executor.close()
    assert outcome.ran == spec.runs
    return canonical(store.table().to_pylist())


def test_the_local_pool_and_a_dask_cluster_give_the_same_table(
    small_spec: Path, tmp_path: Path
) -> None:
    distributed = pytest.importorskip("distributed")
    local = sweep_with(small_spec, tmp_path / "local", LocalPool(2), 2)
    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
    ) as cluster:
        cluster_rows = sweep_with(
            small_spec, tmp_path / "dask", DaskCluster(cluster.scheduler_address), 2
        )
    assert cluster_rows == local
    assert len(local) == 8 and all(r["status"] == "ok" for r in local)
    # and the pool's rows are the simulator's: one run again in this process
    first = load_spec(small_spec).tasks()[0]
    assert canonical([worker.run_task(first)]) == local[:1]


def test_a_run_that_raises_is_a_failed_row_and_the_sweep_goes_on(tmp_path: Path) -> None:
    # a drawn input delay the loader refuses (at most 16) in half of the draws
    population = spec_document()["population"]
    population["delay"] = {
        "key": "scenario.plant.input_delay_samples",
        "value": {"choice": [40, 0]},
    }
    spec_path = write_spec(tmp_path, spec_document(draws=6, population=population))
    rows = sweep_with(spec_path, tmp_path / "out", LocalPool(2), 2)
    failed = [r for r in rows if r["status"] == "failed"]
    assert failed and len(failed) < len(rows)
    assert all(r["delay"] == 40 for r in failed) and all(
        r["delay"] == 0 for r in rows if r not in failed
    )
    assert all("input_delay_samples" in r["error"] and "ConfigError" in r["error"] for r in failed)
    assert all(r["rms_tracking_error"] is None for r in failed)


def test_a_run_whose_simulation_raises_is_a_failed_row(
    small_spec: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import drivectl.sim

    def broken(*args: object, **kwargs: object) -> None:
        raise RuntimeError("the plant's integrator met a nan")

    monkeypatch.setattr(drivectl.sim, "simulate", broken)
    row = worker.run_task(load_spec(small_spec).tasks()[0])
    assert row["status"] == "failed"
    assert row["error"].startswith(
        "RuntimeError: the plant's integrator met a nan at test_execute.py:"
    )


def test_batches_cover_every_run_once(small_spec: Path) -> None:
    tasks = load_spec(write_spec(small_spec.parent, spec_document(draws=500), "big.yaml")).tasks()
    for workers in (1, 2, 8):
        batches = batches_of(tasks, workers)
        assert [t.run_id for b in batches for t in b] == [t.run_id for t in tasks]
        assert max(len(b) for b in batches) <= 32
        assert len(batches) >= min(len(tasks), 20 * workers) // 2
