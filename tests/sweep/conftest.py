"""Small sweeps for the tests: the lesson's motor for 6 s (its first plant segment), so a
run takes tens of milliseconds."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]


def spec_document(draws: int = 4, **changes: Any) -> dict[str, Any]:
    doc: dict[str, Any] = {
        "name": "small",
        "draws": draws,
        "seed": 5,
        "configs": [str(ROOT / "config/drive.yaml")],
        "scenarios": [str(ROOT / "config/scenarios/lesson.yaml")],
        "grid": {
            "config.estimator.kind": ["rls", "normalized_gradient"],
            "scenario.duration": [6.0],
        },
        "population": {
            "inertia": {
                "key": "scenario.plant.segments.*.inertia",
                "scale": {"uniform": [0.8, 1.2]},
            },
            "load": {
                "key": "scenario.plant.segments.*.load_torque",
                "scale": {"normal": {"mean": 1.0, "std": 0.1, "clip": [0.8, 1.2]}},
            },
            "quantum": {
                "key": "scenario.plant.encoder_quantum",
                "value": {"choice": [0.001, 0.01]},
            },
        },
        "correlations": [{"between": ["inertia", "load"], "rho": 0.5}],
        "worst": 2,
    }
    doc.update(changes)
    return doc


def write_spec(folder: Path, doc: dict[str, Any], name: str = "spec.yaml") -> Path:
    path = folder / name
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


@pytest.fixture
def small_spec(tmp_path: Path) -> Path:
    return write_spec(tmp_path, spec_document())


def canonical(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Rows comparable with ==: nan as None (nan != nan), in run-id order."""

    def value(v: Any) -> Any:
        return None if isinstance(v, float) and math.isnan(v) else v

    return sorted(
        ({k: value(v) for k, v in row.items()} for row in rows), key=lambda r: str(r["run_id"])
    )
