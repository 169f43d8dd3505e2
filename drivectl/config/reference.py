"""The reference segment syntax shared by scenarios and the daemon's ``reference.profile``."""

from __future__ import annotations

import math

from drivectl.config.schema import Node
from drivectl.core.reference import Constant, Ramp, ReferenceProfile, Segment, Sine, Sines
from drivectl.errors import ConfigError


def reference_profile(node: Node, duration_s: float | None) -> ReferenceProfile:
    """The scenario's ``reference:`` segment list (also the daemon's profile source)."""
    items = node.items(min_length=1)
    segments = []
    previous_until = 0.0
    for i, item in enumerate(items):
        seg = _segment(item, is_last=i == len(items) - 1)
        if not seg.until_s > previous_until:
            raise ConfigError(
                item.source,
                item.child_path("until"),
                f"a time after the previous segment's end {previous_until!r}",
                repr(seg.until_s),
            )
        previous_until = seg.until_s
        segments.append(seg)
    if duration_s is not None and previous_until < duration_s - 1e-9:
        raise ConfigError(
            node.source,
            items[-1].child_path("until"),
            f"the last segment to reach the duration {duration_s!r} (or omit until)",
            repr(previous_until),
        )
    return ReferenceProfile(tuple(segments))


def _segment(node: Node, *, is_last: bool) -> Segment:
    shapes = ("constant", "ramp", "offset")
    node.keys(required=(), optional=("until", "constant", "ramp", "offset", "sines"))
    present = [k for k in shapes if k in node]
    if len(present) != 1:
        raise node.fail(
            "exactly one of constant, ramp, offset (with sines)",
            "neither" if not present else "both " + " and ".join(present),
        )
    if "until" in node:
        until = node["until"].number(gt=0.0)
    elif is_last:
        until = float("inf")
    else:
        raise ConfigError(
            node.source,
            node.child_path("until"),
            "a value (only the last segment may omit it)",
            "nothing",
        )
    kind = present[0]
    shape: Constant | Ramp | Sines
    if kind == "constant":
        shape = Constant(node["constant"].number())
    elif kind == "ramp":
        ramp = node["ramp"]
        if not isinstance(ramp.value, list) or len(ramp.value) != 2:
            raise ramp.fail("a pair [start_value, end_value]")
        start = Node(ramp.source, ramp.child_path(0), ramp.value[0]).number()
        end = Node(ramp.source, ramp.child_path(1), ramp.value[1]).number()
        if not math.isfinite(until):
            raise ConfigError(
                node.source, node.child_path("until"), "an end time for a ramp", "nothing"
            )
        shape = Ramp(start, end)
    else:
        sines = []
        if "sines" in node:
            for s in node["sines"].items(min_length=1):
                s.keys(required=("amplitude", "frequency_hz"), optional=("phase",))
                sines.append(
                    Sine(
                        s["amplitude"].number(),
                        s["frequency_hz"].number(ge=0.0),
                        s["phase"].number() if "phase" in s else 0.0,
                    )
                )
        shape = Sines(node["offset"].number(), tuple(sines))
    return Segment(until, shape)
