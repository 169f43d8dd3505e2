"""Benchmark: drivectl sweep's throughput and its cost per run over the simulation alone.

    .venv/bin/python tools/bench_sweep.py [--runs N] [--full]

The lesson scenario (30 s at 50 Hz, config/drive.yaml, rls), its motor drawn with 20 %
tolerances, N runs (default 400) each way, all in one process's run so that the ratios
compare like with like on this (shared) machine:

- ``simulate()`` alone and the worker's ``run_task`` (the sim, the run's documents read
  through the config loader, its row), in this process, run by run in turn (a pair per
  run, so that the machine's drift over minutes is in both); and ``simulate()`` alone
  in two processes at once (half the runs each): the two cores' contention;
- ``drivectl sweep``'s runner with a local pool of 1 and of 2 workers, and with a
  two-worker ``dask.distributed.LocalCluster`` (loopback, started before the clock),
  each into a fresh Parquet store: runs per second, the workers' time per run, and the
  scheduling's share: the part of wall x workers the workers did not spend in runs
  (they time their batches, in the same sweep: the overhead against the runs alone).

``--full``: then a 10,000-run sweep on 2 local workers, timed end to end (the README's
target: under 10 minutes on 2 cores).
"""

from __future__ import annotations

import argparse
import importlib
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from drivectl import build_kind  # noqa: E402
from drivectl.sim import simulate  # noqa: E402
from drivectl.sweep.execute import DaskCluster, LocalPool  # noqa: E402
from drivectl.sweep.runner import Outcome, run_sweep  # noqa: E402
from drivectl.sweep.spec import RunTask, SweepSpec, load_spec  # noqa: E402
from drivectl.sweep.store import Store  # noqa: E402
from drivectl.sweep.worker import build, run_task  # noqa: E402

distributed: Any = importlib.import_module("distributed")  # (its annotations are partial)


def write_spec(folder: Path, runs: int) -> Path:
    tolerance = {"uniform": [0.8, 1.2]}
    keys = ("inertia", "viscous_friction", "torque_constant", "load_torque")
    doc = {
        "name": "bench",
        "draws": runs,
        "seed": 11,
        "configs": [str(ROOT / "config/drive.yaml")],
        "scenarios": [str(ROOT / "config/scenarios/lesson.yaml")],
        "population": {
            k: {"key": f"scenario.plant.segments.*.{k}", "scale": tolerance} for k in keys
        },
    }
    path = folder / f"bench-{runs}.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def floor_chunk(spec_path: str, first: int, stop: int) -> float:
    """Seconds of ``simulate()`` alone for runs first..stop-1 of the spec (in a process
    of its own: the pool's)."""
    tasks = load_spec(spec_path).tasks()[first:stop]
    pairs = [build(t) for t in tasks]
    simulate(*pairs[0], keep="plot")  # (warm: imports, first-call costs)
    start = time.perf_counter()
    for scenario, drive in pairs:
        simulate(scenario, drive, keep="plot")
    return time.perf_counter() - start


def paired(tasks: list[RunTask]) -> tuple[float, float]:
    """Seconds per run of ``simulate()`` and of ``run_task``, run by run in turn."""
    pairs = [build(t) for t in tasks]
    simulate(*pairs[0], keep="plot")
    sim_s = task_s = 0.0
    for task, (scenario, drive) in zip(tasks, pairs, strict=True):
        start = time.perf_counter()
        simulate(scenario, drive, keep="plot")
        middle = time.perf_counter()
        run_task(task)
        sim_s += middle - start
        task_s += time.perf_counter() - middle
    return sim_s / len(tasks), task_s / len(tasks)


def timed_sweep(spec: SweepSpec, out: Path, executor: Any, workers: int) -> Outcome:
    store = Store(out, spec)
    try:
        outcome = run_sweep(spec, store, executor, workers)
    finally:
        executor.close()
    assert outcome.ran == spec.runs and outcome.failed == 0, outcome
    return outcome


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=400)
    parser.add_argument("--full", action="store_true", help="and a 10,000-run sweep")
    args = parser.parse_args()
    print(f"drivectl build: {build_kind()}; lesson scenario, {args.runs} runs each way")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        spec_path = write_spec(folder, args.runs)
        spec = load_spec(spec_path)
        tasks = spec.tasks()
        floor, in_worker = paired(tasks)
        half = args.runs // 2
        with ProcessPoolExecutor(2, mp_context=get_context("spawn")) as pool:
            chunks = [(0, half), (half, 2 * half)]
            seconds = list(pool.map(floor_chunk, [str(spec_path)] * 2, *zip(*chunks, strict=True)))
        floor2 = sum(seconds) / (2 * half)
        print(f"  simulate() alone          {floor * 1e3:7.2f} ms per run")
        print(
            f"  simulate() alone, 2 processes at once {floor2 * 1e3:7.2f} ms per run each "
            f"({(floor2 / floor - 1) * 100:+.1f} %: the two cores' contention; measured "
            "after the above: the machine's drift is in it)"
        )
        print(
            f"  run_task in this process  {in_worker * 1e3:7.2f} ms per run "
            f"({(in_worker / floor - 1) * 100:+.1f} % over simulate)"
        )
        floors = {1: floor, 2: floor2}
        ways: list[tuple[str, Any, int]] = [
            ("local pool, 1 worker", lambda: LocalPool(1), 1),
            ("local pool, 2 workers", lambda: LocalPool(2), 2),
        ]
        for name, make, workers in ways:
            outcome = timed_sweep(spec, folder / name.replace(" ", "-"), make(), workers)
            report(name, outcome, workers, floors[workers])
        with distributed.LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
        ) as cluster:
            executor = DaskCluster(cluster.scheduler_address)
            outcome = timed_sweep(spec, folder / "dask", executor, 2)
        report("Dask LocalCluster, 2 workers", outcome, 2, floor2)
        if args.full:
            full = load_spec(write_spec(folder, 10_000))
            done = timed_sweep(full, folder / "full", LocalPool(2), 2)
            report("10,000 runs, 2 local workers", done, 2, floor2)
            wall = done.wall_s
            print(
                f"  10,000 runs on 2 local workers: {wall / 60:.2f} min "
                f"({10_000 / wall:.1f} runs/s)"
            )
    return 0


def report(name: str, outcome: Outcome, workers: int, floor: float) -> None:
    """Runs per second; the workers' time per run (``floor``: ``simulate()`` alone in as
    many processes, for scale); the scheduling's share: the part of wall x workers not
    spent in runs (the workers time their batches, in the same sweep)."""
    rate = outcome.ran / outcome.wall_s
    per_run = outcome.busy_s / outcome.ran
    scheduling = 1.0 - outcome.busy_share(workers)
    print(
        f"  {name:<29} {rate:6.1f} runs/s; in the workers {per_run * 1e3:6.2f} ms per run "
        f"(simulate() alone: {floor * 1e3:.2f}); "
        f"scheduling {100 * scheduling:.1f} % of the workers' time; "
        f"10,000 runs: {10_000 / rate / 60:.1f} min"
    )


if __name__ == "__main__":
    sys.exit(main())
