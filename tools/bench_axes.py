"""Several axes at up to 1 kHz in real time: the daemon against the emulator in a process
of its own, over python-can's udp_multicast inside a network namespace this script makes.

    .venv/bin/python tools/bench_axes.py [--seconds 60] [--configs 1x1000,3x1000,8x1000]
                                         [--realtime both|on|off]

Per configuration (axes x rate in Hz): a config of that many drivectl-protocol axes
(config/two-axes.yaml's axis on nodes 1..n), a scenario of as many lesson motors, the
daemon run for ``--seconds`` and the emulator until the daemon is done.  Reported:

- late commands: samples in which an enabled drive got no command before its next
  feedback frame went out (the emulator counts them; its latch is lockstep);
- the daemon's latency per sample, from recv() to the command's send, and from the bus's
  receive timestamp (the frame's wait in the socket included: what the axes ahead of it
  in the queue cost) to the send: p50 over the axes' medians, p99 and max the worst axis's;
- the daemon's CPU per axis-sample (utime + stime over the run's middle, /proc/PID/stat);
- the emulator's late deadlines (a deadline met more than a period late), so that a slow
  emulator is not blamed on the daemon;
- the first stop: the axis that went to SAFE_STOP or FAULT of its own accord, why and
  when (with ``safety.group: all`` every other axis follows it).

With ``--realtime on`` the daemon's config asks for SCHED_FIFO 50, CPU 1 and mlockall, and
the emulator runs on CPU 0 at SCHED_FIFO 40 (chrt, taskset); ``off``: neither, the kernel
places both.

The namespace (``ip netns add``, loopback up, a multicast route on it) keeps the
multicast traffic inside it; both processes run there (``ip netns exec``), and it is
deleted at the end.  Needs root.  The machine's own wake-up latency comes first
(cyclictest, from Debian's rt-tests, when installed), so that its stalls are not blamed on
drivectl.  In the bench the daemon's feedback timeout and the drives' watchdogs are 0.5 s:
one stall of the machine does not end a run.  Prints the figures (README, "Several axes"); asserts
nothing.
"""

from __future__ import annotations

import argparse
import copy
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import yaml

ROOT = Path(__file__).resolve().parents[1]
GROUP = "239.74.163.2"  # IPv4 multicast group, inside the namespace only
PORT = 43113
CLOCK_TICK_S = 1.0 / os.sysconf("SC_CLK_TCK")
STALL_ROOM_S = 0.5  # the daemon's feedback timeout and the drives' watchdogs in the bench
STATUS = re.compile(
    r"status: (?:axis (\S+): )?\S+, (\w+), (\d+) samples \(([\d.]+)/s\), latency p50 (\d+) us "
    r"p99 (\d+) us max (\d+) us \(from the bus's timestamp: p50 (\d+) us p99 (\d+) us "
    r"max (\d+) us\)"
)
EMULATED = re.compile(
    r"emulation of \S+/(\S+) ended after (\d+) samples: (\d+) late deadlines, (\d+) commands "
    r"rejected, (\d+) samples without a command"
)


def bus(n_axes: int, rate_hz: float) -> dict[str, Any]:
    """The bus a configuration needs: classic 1 Mbit/s while it fits (3 axes at 1 kHz is
    81 % of it: max_load 0.85), else CAN FD at 1 and 8 Mbit/s."""
    classic = n_axes * 2 * rate_hz * 135 / 1e6
    can: dict[str, Any] = {"interface": "udp_multicast", "channel": GROUP, "port": PORT}
    can["bitrate"] = 1_000_000
    if classic > 0.85:
        can.update(fd=True, data_bitrate=8_000_000)
    elif classic > 0.8:
        can["max_load"] = 0.85
    return can


def write_inputs(folder: Path, n_axes: int, rate_hz: float, seconds: float, rt: bool) -> Path:
    """A config and a scenario for ``n_axes`` lesson motors at ``rate_hz``; the config."""
    two = yaml.safe_load((ROOT / "config/two-axes.yaml").read_text())
    lesson = yaml.safe_load((ROOT / "config/scenarios/lesson.yaml").read_text())
    ts = 1.0 / rate_hz
    axes, plays = [], []
    for i in range(1, n_axes + 1):
        axis = copy.deepcopy(two["axes"][0])
        axis.update(name=f"j{i}", sample_time=ts)
        axis["wire"] = {"profile": "drivectl", "dbc": str(ROOT / "config/drivectl.dbc")}
        axis["wire"]["node_id"] = i
        # one stall of the machine (cyclictest shows them) must not end the measurement:
        # the timeouts are raised; the stalls show in the maxima
        axis["safety"]["feedback_timeout"] = STALL_ROOM_S
        axes.append(axis)
        play = {k: lesson[k] for k in ("plant", "reference")}
        plays.append({"name": f"j{i}", "sample_time": ts, **play})
    config: dict[str, Any] = {"can": bus(n_axes, rate_hz), "log_interval": seconds}
    if rt:
        config["realtime"] = {"scheduler": "fifo", "priority": 50, "cpus": [1]}
        config["realtime"]["lock_memory"] = True
    config["axes"] = axes
    path = folder / "axes.yaml"
    path.write_text(yaml.safe_dump(config, sort_keys=False))
    scenario = {"name": "bench", "duration": 3600.0, "seed": 1, "axes": plays}
    (folder / "scenario.yaml").write_text(yaml.safe_dump(scenario, sort_keys=False))
    return path


STOP = re.compile(
    r"(\d\d):(\d\d):(\d\d),(\d{3}) \w+ drivectl\.run: (?:axis (\S+): )?supervisor: \w+ -> "
    r"(SAFE_STOP|FAULT) on (\w+)"
)
STARTED = re.compile(r"(\d\d):(\d\d):(\d\d),(\d{3}) \w+ drivectl\.run: .*adaptive loop running")


def _clock_s(match: re.Match[str]) -> float:
    h, m, s, ms = (int(match.group(i)) for i in range(1, 5))
    return h * 3600 + m * 60 + s + ms / 1000


def first_stop(text: str) -> str:
    """The first stop of its own accord (not a group stop), its axis and trigger and when
    (seconds after the first axis started), or "none"."""
    started = STARTED.search(text)
    for stop in STOP.finditer(text):
        if stop.group(7) != "group_stop" and started is not None:
            at = _clock_s(stop) - _clock_s(started)
            return f"{stop.group(5) or 'the axis'}: {stop.group(7)} at {at:.1f} s"
    return "none"


def cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) * CLOCK_TICK_S  # utime, stime


def run_one(ns: str, n_axes: int, rate_hz: float, seconds: float, rt: bool) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        config = write_inputs(folder, n_axes, rate_hz, seconds, rt)
        inside = ["ip", "netns", "exec", ns]
        py = [sys.executable, "-m", "drivectl"]
        # real-time on: the emulator, which stands for drives with their own hardware
        # deadlines, gets CPU 0 and SCHED_FIFO 40 (below the daemon's 50)
        pin = ["chrt", "-f", "40", "taskset", "-c", "0"] if rt else []
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        d_log, e_log = folder / "daemon.txt", folder / "emulator.txt"
        with d_log.open("w") as d_out, e_log.open("w") as e_out:
            daemon = subprocess.Popen(
                [*inside, *py, "run", "--config", str(config), "--duration", str(seconds + 1)],
                cwd=ROOT,
                stdout=d_out,
                stderr=subprocess.STDOUT,
                env=env,
            )
            deadline = time.monotonic() + 60.0
            while "warmed up" not in d_log.read_text() and time.monotonic() < deadline:
                time.sleep(0.05)
            emulate = ["emulate", str(folder / "scenario.yaml"), "--config", str(config)]
            emulate += ["--watchdog-timeout", str(STALL_ROOM_S)]
            emulator = subprocess.Popen(
                [*inside, *pin, *py, *emulate, "--forever"],
                cwd=ROOT,
                stdout=e_out,
                stderr=subprocess.STDOUT,
                env=env,
            )
            time.sleep(min(5.0, seconds / 4))
            t0, c0 = time.monotonic(), cpu_s(daemon.pid)
            time.sleep(seconds * 0.75 - min(5.0, seconds / 4))
            t1, c1 = time.monotonic(), cpu_s(daemon.pid)
            daemon.wait(seconds + 60)
            emulator.terminate()
            emulator.wait(30)
        text, emu = d_log.read_text(), e_log.read_text()
    rows = STATUS.findall(text)
    done = EMULATED.findall(emu)
    if len(rows) < n_axes or len(done) < n_axes:
        raise SystemExit(f"{n_axes} x {rate_hz:g} Hz: no figures\n{text[-2000:]}\n{emu[-2000:]}")
    rows = rows[-n_axes:]
    return {
        "late": sum(int(d[4]) for d in done),
        "emu_late": sum(int(d[2]) for d in done),
        "samples": sum(int(r[2]) for r in rows),
        "p50": statistics.median(int(r[4]) for r in rows),
        "p99": max(int(r[5]) for r in rows),
        "max": max(int(r[6]) for r in rows),
        "q50": statistics.median(int(r[7]) for r in rows),
        "q99": max(int(r[8]) for r in rows),
        "qmax": max(int(r[9]) for r in rows),
        "cpu_us": (c1 - c0) / ((t1 - t0) * n_axes * rate_hz) * 1e6,
        "stops": first_stop(text),
        "states": sorted({r[1] for r in rows}),
        "bus": "CAN FD 1/8 Mbit/s" if bus(n_axes, rate_hz).get("fd") else "1 Mbit/s",
    }


def machine_jitter(seconds: float) -> str:
    """The machine's own wake-up latency (cyclictest: SCHED_FIFO 50 on CPU 1, memory locked,
    a 1 ms timer), or why it was not measured."""
    if shutil.which("cyclictest") is None:
        return "not measured (cyclictest: apt-get install rt-tests)"
    cmd = ["cyclictest", "-m", "-q", "-p", "50", "-a", "1", "-t", "1", "-i", "1000"]
    out = subprocess.run([*cmd, "-D", str(int(seconds))], capture_output=True, text=True).stdout
    found = re.search(r"Min:\s+(\d+) Act:\s+\d+ Avg:\s+(\d+) Max:\s+(\d+)", out)
    if found is None:
        return f"not measured: {out.strip()[-200:]}"
    return f"min {found.group(1)} us, avg {found.group(2)} us, max {found.group(3)} us"


def netns_up(name: str) -> None:
    for cmd in (
        ["ip", "netns", "add", name],
        ["ip", "netns", "exec", name, "ip", "link", "set", "lo", "up"],
        ["ip", "netns", "exec", name, "ip", "link", "set", "lo", "multicast", "on"],
        ["ip", "netns", "exec", name, "ip", "route", "add", "224.0.0.0/4", "dev", "lo"],
    ):
        subprocess.run(cmd, check=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--configs", default="1x1000,2x1000,3x1000,4x1000,8x1000,8x500")
    parser.add_argument("--realtime", choices=("both", "on", "off"), default="both")
    args = parser.parse_args()
    if os.geteuid() != 0:
        raise SystemExit("bench_axes.py makes a network namespace: run it as root")
    configs = [tuple(float(x) for x in c.split("x")) for c in args.configs.split(",")]
    modes = {"both": (False, True), "on": (True,), "off": (False,)}[args.realtime]
    print(
        f"the machine's wake-up latency over {args.seconds:g} s (cyclictest -m -p 50 -a 1 "
        f"-i 1000): {machine_jitter(args.seconds)}",
        flush=True,
    )
    ns = f"drivectl-bench-{os.getpid()}"
    netns_up(ns)
    print(
        f"{args.seconds:g} s each, daemon and emulator over udp_multicast in netns {ns}; "
        f"latencies in us, CPU in us per axis-sample"
    )
    print(
        "| axes x rate | bus | real-time | late commands | emulator late | latency p50 / p99 / "
        "max | from the bus's timestamp p50 / p99 / max | CPU per axis-sample | first stop |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    try:
        for n, rate in configs:
            for rt in modes:
                f = run_one(ns, int(n), rate, args.seconds, rt)
                print(
                    f"| {int(n)} x {rate:g} Hz | {f['bus']} | {'on' if rt else 'off'} | "
                    f"{f['late']} of {f['samples']} | {f['emu_late']} | "
                    f"{f['p50']:.0f} / {f['p99']} / {f['max']} | "
                    f"{f['q50']:.0f} / {f['q99']} / {f['qmax']} | {f['cpu_us']:.1f} | "
                    f"{f['stops']} |",
                    flush=True,
                )
    finally:
        subprocess.run(["ip", "netns", "del", ns], check=False)


if __name__ == "__main__":
    main()
