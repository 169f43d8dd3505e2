"""Keys of a document changed by path (drivectl/config/overrides.py)."""

from __future__ import annotations

import pytest

from drivectl.config.overrides import KeyPathError, expand, scale_key, set_key, values_at

DOC = {
    "plant": {
        "segments": [{"start": 0.0, "inertia": 0.02}, {"start": 15.0, "inertia": 0.032}],
        "encoder_quantum": 0.01,
    },
    "seed": 14,
}


def test_set_reaches_a_key_and_leaves_the_original_as_it_was() -> None:
    out = set_key(DOC, "plant.encoder_quantum", 0.001)
    assert out["plant"]["encoder_quantum"] == 0.001
    assert DOC["plant"]["encoder_quantum"] == 0.01  # type: ignore[index]


def test_a_star_reaches_every_item_of_a_list() -> None:
    out = scale_key(DOC, "plant.segments.*.inertia", 1.5)
    assert [s["inertia"] for s in out["plant"]["segments"]] == [0.02 * 1.5, 0.032 * 1.5]
    assert values_at(out, "plant.segments.1.inertia") == [0.032 * 1.5]
    assert expand(out, "plant.segments.*.inertia") == [
        "plant.segments.0.inertia",
        "plant.segments.1.inertia",
    ]


def test_set_adds_a_missing_key_and_its_mappings() -> None:
    out = set_key(DOC, "safety.residual_threshold", 0.3)
    assert out["safety"] == {"residual_threshold": 0.3}


@pytest.mark.parametrize(
    ("edit", "path", "message"),
    [
        (scale_key, "plant.segment.*.inertia", "plant.segment: no key 'segment' there"),
        (scale_key, "plant.segments.2.inertia", "plant.segments.2: an index below 2 or *"),
        (scale_key, "seed.x", "seed.x: seed is no mapping or list"),
        (scale_key, "plant", "plant: a number to scale, got dict"),
        (set_key, "plant..x", "a dotted key path"),
    ],
)
def test_a_path_that_leads_nowhere_says_which_part(edit: object, path: str, message: str) -> None:
    with pytest.raises(KeyPathError) as caught:
        edit(DOC, path, 2.0)  # type: ignore[operator]
    assert message in str(caught.value)
