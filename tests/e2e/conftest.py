"""End-to-end tests on a kernel vcan0: separate processes through python-can's socketcan.

They run where the kernel has vcan: natively (as root we create vcan0), or
inside the test VM (tools/vcan-vm), which test_in_vm.py boots from the host.
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
IN_VM = os.environ.get("DRIVECTL_IN_VM") == "1"


def vcan_ready(channel: str = "vcan0") -> str | None:
    """None if ``channel`` is a usable CAN interface here, else why not."""
    try:
        s = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    except (AttributeError, OSError) as exc:
        return f"no CAN sockets in this kernel ({exc})"
    try:
        s.bind((channel,))
    except OSError:
        if os.geteuid() != 0 or shutil.which("ip") is None:
            return f"no {channel} and no root to create it"
        made = subprocess.run(
            ["sh", "-c", f"ip link add dev {channel} type vcan && ip link set up {channel}"],
            capture_output=True,
            text=True,
            check=False,
        )
        if made.returncode != 0:
            return f"cannot create {channel}: {made.stderr.strip()}"
        try:
            s.bind((channel,))
        except OSError as exc:
            return f"{channel} unusable: {exc}"
    finally:
        s.close()
    return None


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Every test here is ``serial``: real-time processes on vcan0, or a VM that takes
    both cores; `make test` runs them alone, after the other tests' parallel run."""
    here = Path(__file__).parent
    for item in items:
        if here in item.path.parents:
            item.add_marker(pytest.mark.serial)


@pytest.fixture(scope="session")
def vcan0() -> str:
    reason = vcan_ready()
    if reason is not None:
        pytest.skip(f"needs a kernel vcan0 ({reason}); test_in_vm.py runs these in a VM")
    return "vcan0"


def drivectl(*args: str) -> list[str]:
    return [sys.executable, "-m", "drivectl", *args]
