from __future__ import annotations

from pathlib import Path

import pytest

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
