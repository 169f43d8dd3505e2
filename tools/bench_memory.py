"""Memory of long runs at 1 kHz: the simulator and the daemon.

    .venv/bin/python tools/bench_memory.py [--sim 60,600,3600] [--out-sim 60,600] [--soak 600]

1. ``drivectl sim`` of the lesson at 1 ms (the shipped drive.yaml at sample_time 0.001)
   stretched to each duration, in a process of its own: peak resident memory (the child's
   ru_maxrss) and samples per second, with ``--json`` and with ``--out`` (the CSV streamed,
   the plots from the bounded copy).
2. ``drivectl run --emulate`` (bench mode: the daemon and the emulated drive in one
   process, in real time) at 1 kHz for ``--soak`` seconds: its resident memory every 10 s
   (/proc/PID/status VmRSS), and the growth after the first minute.

Prints the figures (README, "Long runs"); asserts nothing.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DRIVECTL = [sys.executable, "-m", "drivectl"]


def write_inputs(folder: Path, duration_s: float) -> tuple[Path, Path]:
    """The lesson at 1 ms stretched to ``duration_s``, and drive.yaml at 1 ms."""
    scenario = (ROOT / "config/scenarios/lesson-1ms.yaml").read_text()
    assert "duration: 30.0\n" in scenario
    s_path = folder / f"lesson-1ms-{duration_s:g}s.yaml"
    s_path.write_text(scenario.replace("duration: 30.0\n", f"duration: {duration_s}\n"))
    drive = (ROOT / "config/drive.yaml").read_text()
    assert "sample_time: 0.02 " in drive and "dbc: drivectl.dbc " in drive
    drive = drive.replace("sample_time: 0.02 ", "sample_time: 0.001")
    drive = drive.replace("dbc: drivectl.dbc ", f"dbc: {ROOT / 'config/drivectl.dbc'} ")
    # bench mode runs the drive and the daemon in one interpreter, where a thread may wait
    # a few ms for the other: the feedback timeout 20 ms instead of 3 periods (3 ms)
    assert "  # feedback_timeout: 0.06 " in drive
    drive = drive.replace("  # feedback_timeout: 0.06 ", "  feedback_timeout: 0.02 ")
    d_path = folder / "drive-1ms.yaml"
    d_path.write_text(drive)
    return s_path, d_path


def peak_rss_mb(cmd: list[str]) -> tuple[float, float, str]:
    """Run ``cmd``; (peak resident MB, wall s, stdout)."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    assert proc.stdout is not None
    out = proc.stdout.read().decode()
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"{' '.join(cmd)}: exit status {os.waitstatus_to_exitcode(status)}")
    return usage.ru_maxrss / 1024.0, wall, out  # ru_maxrss: kB on Linux


def bench_sim(durations: list[float], out_durations: list[float], folder: Path) -> None:
    print("| run at 1 kHz | samples | peak RSS | samples/s |")
    print("| --- | --- | --- | --- |")
    for mode, chosen in (("--json", durations), ("--out", out_durations)):
        for duration in chosen:
            scenario, drive = write_inputs(folder, duration)
            args = ["sim", str(scenario), "--config", str(drive)]
            args += ["--json"] if mode == "--json" else ["--out", str(folder / "out")]
            rss, wall, _ = peak_rss_mb([*DRIVECTL, *args])
            n = round(duration * 1000) + 1
            what = f"`drivectl sim` {mode}, {duration:g} s"
            print(f"| {what} | {n:,} | {rss:.0f} MB | {n / wall:,.0f} |")


def rss_kb(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise RuntimeError("no VmRSS")


def bench_soak(seconds: float, folder: Path) -> None:
    scenario, drive = write_inputs(folder, seconds + 30.0)
    cmd = [*DRIVECTL, "run", "--config", str(drive), "--emulate", str(scenario)]
    cmd += ["--duration", str(seconds)]
    log = (folder / "soak.log").open("w")
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=log, stderr=log)
    t0 = time.monotonic()
    readings: list[tuple[float, int]] = []
    while proc.poll() is None:
        time.sleep(10.0)
        if proc.poll() is None:
            readings.append((time.monotonic() - t0, rss_kb(proc.pid)))
    log.close()
    text = (folder / "soak.log").read_text()
    samples = [ln for ln in text.splitlines() if "status:" in ln]
    print(f"\n`drivectl run --emulate` at 1 kHz for {seconds:g} s (bench mode), RSS every 10 s:")
    print(" ".join(f"{t:.0f}s:{kb / 1024:.1f}" for t, kb in readings) + " (MB)")
    after_minute = [kb for t, kb in readings if t >= 60.0]
    if after_minute:
        print(
            f"RSS at 1 min {after_minute[0] / 1024:.2f} MB, at the end "
            f"{after_minute[-1] / 1024:.2f} MB, largest after 1 min "
            f"{max(after_minute) / 1024:.2f} MB: growth after the first minute "
            f"{(max(after_minute) - after_minute[0]) / 1024:.2f} MB"
        )
    print("last status line:", samples[-1].split("status: ", 1)[-1] if samples else "none")
    stops = [ln for ln in text.splitlines() if "-> SAFE_STOP" in ln or "-> FAULT" in ln]
    print(f"SAFE_STOP or FAULT lines: {len(stops)}")
    for line in stops:
        print("  ", line)
    (ROOT / "out").mkdir(exist_ok=True)
    (ROOT / "out/bench-memory-soak.log").write_text(text)  # the daemon's log, to read


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sim", default="60,600,3600", help="s of --json runs")
    parser.add_argument("--out-sim", default="60,600", help="s of --out runs")
    parser.add_argument("--soak", type=float, default=600.0, help="s in bench mode (0: none)")
    args = parser.parse_args()
    import drivectl

    print(f"build: {drivectl.build_kind()}")

    def floats(text: str) -> list[float]:
        return [float(x) for x in text.split(",") if x]

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        bench_sim(floats(args.sim), floats(args.out_sim), folder)
        if args.soak > 0:
            bench_soak(args.soak, folder)


if __name__ == "__main__":
    main()
