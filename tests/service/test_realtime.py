"""The real-time settings, applied to a child process of their own (they change the
process): granted as root; refused settings are one line naming the key and the errno."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from drivectl.cli import main
from drivectl.config import load_config

ROOT = Path(__file__).resolve().parents[2]

CHILD = """
import os, sys
from drivectl.config.service import RealtimeConfig, Scheduler
from drivectl.service.realtime import apply_realtime
from drivectl.errors import RealtimeError
cpus = tuple(map(int, sys.argv[3].split(",")))
cfg = RealtimeConfig(Scheduler(sys.argv[1]), int(sys.argv[2]), cpus, sys.argv[4] == "1")
if sys.argv[5:] == ["as nobody"]:  # a user without privileges
    os.setgid(65534); os.setuid(65534)
if sys.argv[5:] == ["preset"]:  # as systemd's CPUSchedulingPolicy= and ResetOnFork= leave it
    os.sched_setscheduler(0, os.SCHED_FIFO | os.SCHED_RESET_ON_FORK, os.sched_param(10))
    os.sched_setaffinity(0, {0})
try:
    done = apply_realtime(cfg, "rt.yaml")
except RealtimeError as exc:
    print("refused:", exc); sys.exit(3)
status = dict(l.split(":", 1) for l in open("/proc/self/status").read().splitlines())
print("|".join(done))
policy, priority = os.sched_getscheduler(0), os.sched_getparam(0).sched_priority
print(policy, priority, sorted(os.sched_getaffinity(0)), status["VmLck"].split()[0])
"""


def child(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", CHILD, *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )


needs_root = pytest.mark.skipif(os.geteuid() != 0, reason="SCHED_FIFO and mlockall need root")


@needs_root
def test_fifo_affinity_and_locked_memory_are_granted() -> None:
    proc = child("fifo", "10", "0", "1")
    assert proc.returncode == 0, proc.stderr
    done, state = proc.stdout.strip().splitlines()
    assert done.startswith("SCHED_FIFO priority 10|CPUs 0|memory locked (")
    policy, priority, cpus, locked_kb = state.split(" ", 3)
    assert (int(policy), int(priority), cpus) == (os.SCHED_FIFO, 10, "[0]")
    assert int(locked_kb) > 10_000  # the interpreter's pages


@needs_root
def test_settings_in_force_already_are_not_asked_for_again() -> None:
    proc = child("fifo", "10", "0", "0", "preset")
    assert proc.returncode == 0, proc.stderr
    assert (
        proc.stdout.splitlines()[0] == "SCHED_FIFO priority 10 (already set)|CPUs 0 (already set)"
    )


@needs_root
def test_a_policy_the_kernel_refuses_is_one_line() -> None:
    proc = child("fifo", "10", "0", "0", "as nobody")
    assert proc.returncode == 3
    assert proc.stdout.strip() == (
        "refused: rt.yaml: realtime.scheduler: expected the kernel to grant SCHED_FIFO "
        "priority 10, got EPERM (Operation not permitted) (needs root, CAP_SYS_NICE or an "
        "RLIMIT_RTPRIO; or systemd's CPUSchedulingPolicy=)"
    )


def test_a_cpu_that_does_not_exist_is_one_line() -> None:
    proc = child("other", "0", "4000", "0")
    assert proc.returncode == 3
    assert proc.stdout.strip() == (
        "refused: rt.yaml: realtime.cpus: expected the kernel to grant CPUs 4000, "
        "got EINVAL (Invalid argument)"
    )


@pytest.mark.parametrize(
    ("block", "message"),
    [
        (
            "realtime: {priority: 50}",
            "realtime.priority: expected no priority with scheduler other (fifo or rr take "
            "one), got 50",
        ),
        ("realtime: {scheduler: fifo, priority: 100}", "realtime.priority: expected an integer"),
        ("realtime: {cpus: [1, 1]}", "realtime.cpus: expected a list of distinct CPU numbers"),
        ("realtime: {scheduler: deadline}", "realtime.scheduler: expected one of other, fifo, rr"),
    ],
)
def test_bad_realtime_keys_are_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], block: str, message: str
) -> None:
    text = (
        (ROOT / "config/drive.yaml")
        .read_text()
        .replace("dbc: drivectl.dbc", f"dbc: {ROOT}/config/drivectl.dbc")
    )
    path = tmp_path / "drive.yaml"
    path.write_text(text + block + "\n")
    assert main(["check", "--config", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"{path}: {message}") and len(err.splitlines()) == 1


def test_the_default_fifo_priority_is_50(tmp_path: Path) -> None:
    path = tmp_path / "drive.yaml"
    path.write_text((ROOT / "config/drive.yaml").read_text() + "realtime: {scheduler: fifo}\n")
    rt = load_config(path).bus.realtime
    assert (rt.scheduler, rt.priority, rt.cpus, rt.lock_memory) == ("fifo", 50, None, False)
