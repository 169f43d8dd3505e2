"""The sweep spec into a plan (drivectl/sweep/spec.py): the shipped example, pairing, and a
bad spec as one line naming its key."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from drivectl.errors import ConfigError
from drivectl.sweep.spec import load_spec

from .conftest import ROOT, spec_document, write_spec


def test_the_shipped_fleet_spec_plans_both_estimators_on_2000_motors() -> None:
    spec = load_spec(ROOT / "config/sweeps/lesson-fleet.yaml")
    tasks = spec.tasks()
    assert spec.runs == len(tasks) == 4000
    assert [v.label for v in spec.variants] == [
        "drive.yaml config.estimator.kind=rls",
        "drive.yaml config.estimator.kind=normalized_gradient",
    ]
    ids = [t.run_id for t in tasks]
    assert ids == sorted(ids) and len(set(ids)) == len(ids)
    assert ids[0] == "v0-s0-d0000" and ids[-1] == "v1-s0-d1999"
    # draw k: the same motor and noise for both configs (paired)
    rls, gradient = tasks[17], tasks[2017]
    assert (rls.draw, rls.seed, rls.values) == (gradient.draw, gradient.seed, gradient.values)
    assert all(0.8 <= v <= 1.2 for t in tasks for v in t.values)
    config, scenario = gradient.documents()
    assert config["estimator"]["kind"] == "normalized_gradient"
    lesson = [0.020, 0.032]
    inertia = [s["inertia"] for s in scenario["plant"]["segments"]]
    assert inertia == [j * gradient.values[0] for j in lesson]
    assert scenario["seed"] == gradient.seed


def test_the_plan_is_the_same_every_time_it_is_read(small_spec: Path) -> None:
    first, second = load_spec(small_spec), load_spec(small_spec)
    assert first.fingerprint == second.fingerprint
    assert [(t.run_id, t.seed, t.values) for t in first.tasks()] == [
        (t.run_id, t.seed, t.values) for t in second.tasks()
    ]


POPULATION = spec_document()["population"]


@pytest.mark.parametrize(
    ("changes", "key", "expected"),
    [
        ({"draw": 3}, "draw", "did you mean 'draws'"),
        ({"draws": 0}, "draws", "expected an integer >= 1"),
        ({"configs": ["nowhere.yaml"]}, "configs[0]", "a readable YAML file"),
        ({"grid": {"estimator.kind": ["rls"]}}, "grid.estimator.kind", "config. or scenario."),
        (
            {
                "population": {
                    "j": {
                        "key": "scenario.plant.segment.*.inertia",
                        "scale": {"uniform": [0.8, 1.2]},
                    }
                }
            },
            "population.j.key",
            "no key 'segment' there",
        ),
        (
            {"population": {"j": {**POPULATION["inertia"], "value": {"uniform": [0.8, 1.2]}}}},
            "population.j",
            "exactly one of scale, value",
        ),
        (
            {"population": {"j": {"key": "scenario.seed", "scale": {"uniform": [1.2, 0.8]}}}},
            "population.j.scale.uniform",
            "min < max",
        ),
        (
            {
                "population": {
                    "j": {"key": "scenario.seed", "scale": {"uniform": [0, 1], "choice": [1]}}
                }
            },
            "population.j.scale",
            "one of uniform, normal, choice",
        ),
        (
            {"correlations": [{"between": ["inertia", "mass"], "rho": 0.5}]},
            "correlations[0].between[1]",
            "one of",
        ),
        (
            {"grid": {"config.estimator.kind": ["rls", "kalman"]}},
            "estimator.kind",
            "got 'kalman'",
        ),
    ],
)
def test_a_bad_spec_is_one_line_naming_its_key(
    tmp_path: Path, changes: dict[str, Any], key: str, expected: str
) -> None:
    doc = spec_document(**changes)
    if "draw" in changes:
        del doc["draws"]
    if "population" in changes:
        doc["correlations"] = []  # (they name the shipped population's parameters)
    path = write_spec(tmp_path, doc)
    with pytest.raises(ConfigError) as caught:
        load_spec(path)
    message = str(caught.value)
    assert "\n" not in message
    assert message.startswith(str(path))
    assert key in message and expected in message, message


def test_correlations_no_population_can_have_are_refused(tmp_path: Path) -> None:
    pairs = [("inertia", "load", 0.9), ("load", "quantum", 0.9), ("inertia", "quantum", -0.9)]
    doc = spec_document(correlations=[{"between": [a, b], "rho": r} for a, b, r in pairs])
    with pytest.raises(ConfigError, match=r"correlations: expected correlations jointly possible"):
        load_spec(write_spec(tmp_path, doc))
