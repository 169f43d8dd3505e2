from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from drivectl.config import DriveConfig, FaultSpec
from drivectl.core.supervisor import State
from drivectl.service.safety import FaultCode

ROOT = Path(__file__).resolve().parents[1]


def pytest_configure(config: pytest.Config) -> None:
    """Refuse to test stale compiled modules (mypyc builds them at install: setup.py).

    A compiled module shadows its source; one older than any source would test old
    code (mypyc also compiles in what it knows of the other modules' types).
    """
    native = list((ROOT / "drivectl").rglob("*.so"))
    if not native:
        return
    built = min(p.stat().st_mtime for p in native)
    newer = [p for p in (ROOT / "drivectl").rglob("*.py") if p.stat().st_mtime > built]
    if newer:
        names = ", ".join(str(p.relative_to(ROOT)) for p in newer[:3])
        pytest.exit(
            f"compiled modules are older than {names}: run `make test` (it rebuilds them) "
            "or DRIVECTL_PURE_PYTHON=1 make test",
            returncode=2,
        )


@pytest.fixture
def root() -> Path:
    return ROOT


@pytest.fixture
def check_fault_row() -> Callable[..., None]:
    """The check of a protocol's fault row in the simulator (tests/test_*_sim.py): where
    the supervisor ends, its code, the invariants of the command, and the applied torque
    off within a bound of the fault's start and off from then on."""
    return _check_fault_row


def _check_fault_row(
    columns: dict[str, np.ndarray],
    drive: DriveConfig,
    fault: FaultSpec,
    state: State,
    code: FaultCode,
    within_s: float,
) -> None:
    c = columns
    assert State(int(c["state"][-1])) is state
    assert FaultCode(int(c["fault_code"][-1])) is code
    processed = np.isfinite(c["reference_model"])
    assert np.all(np.isfinite(c["control"][processed]))
    assert np.max(np.abs(c["control"][processed])) <= drive.control.torque_limit
    t, applied = c["time_s"], c["applied_control"]
    zero = t[(t >= fault.start_s - 1e-9) & (applied == 0.0)]
    assert zero.size and zero[0] - fault.start_s <= within_s + 1e-9, zero[:1]
    assert np.all(applied[t >= zero[0] - 1e-9] == 0.0)  # and stays off
