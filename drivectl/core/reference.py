"""Reference profiles r(t): segments in order, each until its ``until`` time (s).

Segment kinds (time inside a segment is measured from the segment's start,
which is the previous segment's ``until``, or 0 for the first):

- ``Constant(value)``;
- ``Ramp(start_value, end_value)``: linear from the start to ``until``;
- ``Sines(offset, sines)``: offset + sum A sin(2 pi f tau + phase).

A segment covers t < until - 1e-9.  After the last segment's ``until`` (if it
has one) the profile holds the value it had there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

TIME_EPS_S = 1e-9


@dataclass(frozen=True, slots=True)
class Constant:
    value: float

    def at(self, tau_s: float, length_s: float) -> float:
        return self.value


@dataclass(frozen=True, slots=True)
class Ramp:
    start_value: float
    end_value: float

    def at(self, tau_s: float, length_s: float) -> float:
        if not math.isfinite(length_s) or length_s <= 0.0:
            return self.start_value
        share = min(max(tau_s / length_s, 0.0), 1.0)
        return self.start_value + (self.end_value - self.start_value) * share


@dataclass(frozen=True, slots=True)
class Sine:
    amplitude: float
    frequency_hz: float
    phase_rad: float = 0.0


@dataclass(frozen=True, slots=True)
class Sines:
    offset: float
    sines: tuple[Sine, ...]

    def at(self, tau_s: float, length_s: float) -> float:
        value = self.offset
        for s in self.sines:
            value += s.amplitude * math.sin(2.0 * math.pi * s.frequency_hz * tau_s + s.phase_rad)
        return value


Shape = Constant | Ramp | Sines


@dataclass(frozen=True, slots=True)
class Segment:
    until_s: float  # math.inf for an open last segment
    shape: Shape


@dataclass(frozen=True, slots=True)
class ReferenceProfile:
    """A piecewise reference; ``value_at(t)`` is pure and cheap."""

    segments: tuple[Segment, ...]

    def __post_init__(self) -> None:
        if not self.segments:
            raise ValueError("a reference profile needs at least one segment")
        previous = 0.0
        for seg in self.segments:
            if not seg.until_s > previous:
                raise ValueError(f"segment ends at {seg.until_s!r} s, not after {previous!r} s")
            previous = seg.until_s

    def value_at(self, t_s: float) -> float:
        start = 0.0
        for seg in self.segments:
            if t_s < seg.until_s - TIME_EPS_S:
                return seg.shape.at(t_s - start, seg.until_s - start)
            start = seg.until_s
        last = self.segments[-1]
        begin = self.segments[-2].until_s if len(self.segments) > 1 else 0.0
        return last.shape.at(last.until_s - begin, last.until_s - begin)

    def sample(self, sample_time_s: float, count: int) -> list[float]:
        """r(t_k) for t_k = k * sample_time_s, k = 0 .. count-1: ``value_at`` in one pass."""
        cursor = ProfileCursor(self)
        return [cursor.value_at(k * sample_time_s) for k in range(count)]


class ProfileCursor:
    """``value_at`` for times that mostly increase: remembers the current segment."""

    __slots__ = ("_end", "_final", "_i", "_profile", "_start")

    def __init__(self, profile: ReferenceProfile) -> None:
        self._profile = profile
        self._i = 0
        self._start = 0.0
        self._end = profile.segments[-1].until_s - TIME_EPS_S
        self._final = profile.value_at(math.inf) if math.isfinite(self._end) else math.nan

    def value_at(self, t_s: float) -> float:
        if not t_s < self._end:
            return self._final  # past the last segment: its final value holds
        segments = self._profile.segments
        if t_s < self._start - TIME_EPS_S:  # went back: start over
            self._i, self._start = 0, 0.0
        i = self._i
        while not t_s < segments[i].until_s - TIME_EPS_S:
            self._start = segments[i].until_s
            i += 1
        self._i = i
        seg = segments[i]
        return seg.shape.at(t_s - self._start, seg.until_s - self._start)
