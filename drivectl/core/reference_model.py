"""The first-order reference model ``y_m[k+1] = a_m y_m[k] + b_m r[k]`` with unit DC gain."""

from __future__ import annotations

import math
from typing import NamedTuple


class ReferenceModel(NamedTuple):
    a_m: float
    b_m: float

    @classmethod
    def from_time_constant(cls, time_constant_s: float, sample_time_s: float) -> ReferenceModel:
        """Exact map of a continuous time constant tau_m: a_m = exp(-Ts / tau_m), b_m = 1 - a_m."""
        if not time_constant_s > 0.0:
            raise ValueError(f"reference time constant must be > 0 s, got {time_constant_s!r}")
        if not sample_time_s > 0.0:
            raise ValueError(f"sample time must be > 0 s, got {sample_time_s!r}")
        a_m = math.exp(-sample_time_s / time_constant_s)
        return cls(a_m, 1.0 - a_m)

    def next(self, y_m: float, reference: float) -> float:
        return self.a_m * y_m + self.b_m * reference
