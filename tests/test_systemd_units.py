"""The shipped unit files: systemd-analyze verify, and the offline security exposure."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
UNITS = ROOT / "config/systemd"
ANALYZE = shutil.which("systemd-analyze")
CI = os.environ.get("CI") == "true"
DRIVECTL = Path(sys.executable).with_name("drivectl")

pytestmark = pytest.mark.skipif(
    ANALYZE is None and not CI, reason="systemd-analyze is not installed (Debian: systemd)"
)


def installed_copy(tmp_path: Path, name: str, instance: str | None = None) -> Path:
    """The unit with ExecStart pointing at this checkout's drivectl (verify wants it to exist)."""
    text = (UNITS / name).read_text().replace("/opt/drivectl/bin/drivectl", str(DRIVECTL))
    target = tmp_path / (name.replace("@.", f"@{instance}.") if instance else name)
    target.write_text(text)
    return target


@pytest.mark.parametrize(
    ("name", "instance"),
    [
        ("drivectl.service", None),
        ("drivectl@.service", "can0"),
        ("drivectl-emulator.service", None),
    ],
)
def test_units_verify(tmp_path: Path, name: str, instance: str | None) -> None:
    assert ANALYZE is not None
    unit = installed_copy(tmp_path, name, instance)
    proc = subprocess.run([ANALYZE, "verify", str(unit)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.strip() == "", proc.stderr


@pytest.mark.parametrize(
    "name", ["drivectl.service", "drivectl@.service", "drivectl-emulator.service"]
)
def test_security_exposure_at_most_1_5(name: str) -> None:
    assert ANALYZE is not None
    proc = subprocess.run(
        [ANALYZE, "security", "--offline=true", str(UNITS / name)],
        capture_output=True,
        text=True,
    )
    found = re.search(r"Overall exposure level for \S+: ([0-9.]+)", proc.stdout)
    assert found, proc.stdout[-500:] + proc.stderr
    assert float(found.group(1)) <= 1.5


def test_the_daemon_unit_is_what_the_brief_asks() -> None:
    text = (UNITS / "drivectl.service").read_text()
    for line in (
        "Type=notify",
        "Restart=on-failure",
        "RestrictAddressFamilies=AF_CAN AF_UNIX AF_NETLINK",
        "DynamicUser=yes",
    ):
        assert line in text.splitlines()
    assert re.search(r"^WatchdogSec=\d", text, re.M)
    assert "PrivateNetwork=yes" not in text  # it would hide can0


def exposure(unit: Path) -> float:
    assert ANALYZE is not None
    proc = subprocess.run(
        [ANALYZE, "security", "--offline=true", str(unit)], capture_output=True, text=True
    )
    found = re.search(r"Overall exposure level for \S+: ([0-9.]+)", proc.stdout)
    assert found, proc.stdout[-500:] + proc.stderr
    return float(found.group(1))


def test_the_real_time_drop_in_verifies_and_keeps_the_exposure(tmp_path: Path) -> None:
    """The unit with config/systemd/drivectl.service.d/realtime.conf folded into its
    [Service] section (what systemd does with a drop-in): still verifies, and its exposure
    is within 0.3 of the unit's own (the issue's bound; measured: unchanged, 0.9)."""
    drop_in = (UNITS / "drivectl.service.d/realtime.conf").read_text()
    settings = [ln for ln in drop_in.splitlines() if ln and ln[0] not in "#["]
    assert {s.split("=", 1)[0] for s in settings} == {
        "CPUSchedulingPolicy",
        "CPUSchedulingPriority",
        "CPUSchedulingResetOnFork",
        "CPUAffinity",
        "LimitMEMLOCK",
    }
    unit = installed_copy(tmp_path, "drivectl.service")
    text = unit.read_text()
    assert "RestrictRealtime=yes" in text.splitlines()  # kept: systemd sets the policy
    unit.write_text(text.replace("[Install]", "\n".join(settings) + "\n\n[Install]"))
    assert ANALYZE is not None
    proc = subprocess.run([ANALYZE, "verify", str(unit)], capture_output=True, text=True)
    assert proc.returncode == 0 and proc.stderr.strip() == "", proc.stderr
    (tmp_path / "base").mkdir()
    base = exposure(installed_copy(tmp_path / "base", "drivectl.service"))
    assert exposure(unit) <= base + 0.3
