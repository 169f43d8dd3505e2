"""drivectl.core and drivectl.protocols are pure: no I/O, no clock, no threads, no logging,
no globals written."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "drivectl"
CORE = PACKAGE / "core"
PURE = sorted([*CORE.glob("*.py"), *(PACKAGE / "protocols").glob("*.py")])
FORBIDDEN_MODULES = {"can", "yaml", "os", "time", "threading", "logging", "socket", "sys", "random"}
FORBIDDEN_CALLS = {"open", "print", "input", "exec", "eval"}


@pytest.mark.parametrize("path", PURE, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_core_module_is_pure(path: Path) -> None:
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            names = {(node.module or "").split(".")[0]}
        else:
            names = set()
        assert not names & FORBIDDEN_MODULES, f"{path.name}:{node.lineno} imports {names}"
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
            assert node.func.id not in FORBIDDEN_CALLS, (
                f"{path.name}:{node.lineno} calls {node.func.id}"
            )
        assert not isinstance(node, ast.Global), f"{path.name}:{node.lineno} writes a global"


def test_the_scan_sees_the_modules() -> None:
    assert {p.name for p in CORE.glob("*.py")} >= {"zoh.py", "estimators.py", "law.py", "loop.py"}


def test_the_scan_sees_the_protocols() -> None:
    assert {p.name for p in PURE} >= {"base.py", "drivectl.py", "registry.py"}
