"""The compiled build and the pure one compute the same: every sim column bit for bit
(what lets ``make test-pure`` leave the long ``figures`` tests to the compiled run)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import drivectl

ROOT = Path(__file__).resolve().parents[1]

SCRIPT = """
import hashlib, sys
from drivectl import build_kind
from drivectl.config import load_config, load_scenario
from drivectl.identify import Options, run_sim
from drivectl.sim import simulate
root = sys.argv[1]
print(build_kind())
for scenario, config in (("lesson", "drive"), ("lesson-delay1", "drive-delay1"),
                         ("sensor-failure", "drive"), ("lesson", "cia402")):
    sc = load_scenario(f"{root}/config/scenarios/{scenario}.yaml")
    result = simulate(sc, load_config(f"{root}/config/{config}.yaml").axes[0])
    h = hashlib.sha256()
    for name in sorted(result.columns):
        h.update(name.encode()); h.update(result.columns[name].tobytes())
    print(scenario, config, h.hexdigest())
sc = load_scenario(f"{root}/config/scenarios/lesson.yaml")
exc = run_sim(sc, load_config(f"{root}/config/drive.yaml").axes[0], Options()).excitation
print("identify", hashlib.sha256(exc.velocity.tobytes() + exc.torque.tobytes()).hexdigest())
"""


@pytest.mark.skipif(
    drivectl.build_kind() != "compiled (mypyc)", reason="only the compiled build has a twin"
)
def test_the_compiled_and_the_pure_build_simulate_bit_for_bit(tmp_path: Path) -> None:
    pure = tmp_path / "pure"
    shutil.copytree(ROOT / "drivectl", pure / "drivectl", ignore=shutil.ignore_patterns("*.so"))

    def run(path: Path) -> list[str]:
        done = subprocess.run(
            [sys.executable, "-c", SCRIPT, str(ROOT)],
            env={"PYTHONPATH": str(path), "PATH": "/usr/bin:/bin"},
            capture_output=True,
            text=True,
            check=True,
            cwd=tmp_path,
        )
        return done.stdout.splitlines()

    compiled, uncompiled = run(ROOT), run(pure)
    assert compiled[0] == "compiled (mypyc)" and uncompiled[0] == "pure Python"
    assert compiled[1:] == uncompiled[1:]
    assert len(compiled) == 6
