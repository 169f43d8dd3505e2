"""The emulated motor: piecewise-constant ZOH parameters, noise and an encoder.

Pure: the random generator is passed in.  Semantics (the scenario schema):
the plant segment in force at t_k is the last whose start <= t_k + 1e-9;
y[k+1] = a_k y[k] + b_k v[k] + d_k + N(0, sigma_p); the measurement is
quantize(y + N(0, sigma_m)) with quantize(x) = q * round(x / q), half to even.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from drivectl.core.reference import TIME_EPS_S
from drivectl.core.zoh import DiscretePlant, discretize


@dataclass(frozen=True, slots=True)
class MotorSegment:
    """Physical motor parameters from ``start_s`` on."""

    start_s: float
    inertia_kg_m2: float
    viscous_friction_nm_s: float
    torque_constant_nm: float
    load_torque_nm: float

    def load_offset(self, extra_load_nm: float, sample_time_s: float) -> float:
        """The change of d that an extra load torque makes on this motor (a load step)."""
        return discretize(
            self.inertia_kg_m2,
            self.viscous_friction_nm_s,
            self.torque_constant_nm,
            extra_load_nm,
            sample_time_s,
        ).d


def quantize(x: float, quantum: float) -> float:
    if quantum <= 0.0:
        return x
    return quantum * round(x / quantum)


class PlantSchedule:
    """The discrete (a, b, d) of each motor segment at one sample time."""

    def __init__(self, segments: Sequence[MotorSegment], sample_time_s: float) -> None:
        if not segments or abs(segments[0].start_s) > TIME_EPS_S:
            raise ValueError("the first plant segment must start at 0 s")
        self.starts_s = tuple(s.start_s for s in segments)
        self._last = 0
        self.plants = tuple(
            discretize(
                s.inertia_kg_m2,
                s.viscous_friction_nm_s,
                s.torque_constant_nm,
                s.load_torque_nm,
                sample_time_s,
            )
            for s in segments
        )

    def index_at(self, t_s: float) -> int:
        """The index of the segment in force at t_s (the last whose start <= t_s + 1e-9)."""
        i = self._last
        starts = self.starts_s
        if starts[i] > t_s + TIME_EPS_S:  # went back: start over
            i = 0
        while i + 1 < len(starts) and starts[i + 1] <= t_s + TIME_EPS_S:
            i += 1
        self._last = i
        return i

    def at(self, t_s: float) -> DiscretePlant:
        return self.plants[self.index_at(t_s)]

    def index_at_samples(self, n_samples: int, sample_time_s: float) -> np.ndarray:
        """The segment index in force at each t_k = k Ts, k = 0 .. n_samples - 1."""
        t = np.arange(n_samples) * sample_time_s
        starts = np.asarray(self.starts_s)
        return np.searchsorted(starts, t + TIME_EPS_S, side="right") - 1
