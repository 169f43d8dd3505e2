"""Exact zero-order-hold discretization of the motor, and physical prior ranges.

Continuous model (units: SI; torque command ``u`` in the drive's torque unit,
so ``torque_constant`` is N*m per command unit):

    J w' = -B w + Kt u - tau_L

Held constant over one sample period ``Ts`` this integrates exactly to

    w[k+1] = a w[k] + b u[k] + d,
    a = exp(-B Ts / J),  b = Kt/B (1 - a),  d = -tau_L/B (1 - a),

with the B -> 0 limit a = 1, b = Kt Ts / J, d = -tau_L Ts / J.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import NamedTuple


class DiscretePlant(NamedTuple):
    """The sampled plant ``y[k+1] = a y[k] + b u[k-n] + d`` (velocity in rad/s)."""

    a: float
    b: float
    d: float


@dataclass(frozen=True, slots=True)
class ParameterBox:
    """The projection set Omega = [a_min, a_max] x [b_min, b_max] x [d_min, d_max]."""

    a_min: float
    a_max: float
    b_min: float
    b_max: float
    d_min: float
    d_max: float

    def contains(self, a: float, b: float, d: float, tol: float = 0.0) -> bool:
        return (
            self.a_min - tol <= a <= self.a_max + tol
            and self.b_min - tol <= b <= self.b_max + tol
            and self.d_min - tol <= d <= self.d_max + tol
        )

    def project(self, a: float, b: float, d: float) -> DiscretePlant:
        """Euclidean projection onto the box (coordinate-wise clipping)."""
        return DiscretePlant(
            min(max(a, self.a_min), self.a_max),
            min(max(b, self.b_min), self.b_max),
            min(max(d, self.d_min), self.d_max),
        )


def _one_minus_exp_over_x(x: float) -> float:
    """(1 - exp(-x)) / x, accurate for small x and equal to 1 at x = 0."""
    if x < 1e-8:
        return 1.0 - 0.5 * x
    return -math.expm1(-x) / x


def discretize(
    inertia_kg_m2: float,
    viscous_friction_nm_s: float,
    torque_constant_nm: float,
    load_torque_nm: float,
    sample_time_s: float,
) -> DiscretePlant:
    """Exact ZOH (a, b, d) of the motor; B = 0 gives the integrator limit."""
    if not inertia_kg_m2 > 0.0:
        raise ValueError(f"inertia must be > 0 kg*m^2, got {inertia_kg_m2!r}")
    if not sample_time_s > 0.0:
        raise ValueError(f"sample time must be > 0 s, got {sample_time_s!r}")
    if not viscous_friction_nm_s >= 0.0:
        raise ValueError(f"viscous friction must be >= 0 N*m*s/rad, got {viscous_friction_nm_s!r}")
    x = viscous_friction_nm_s * sample_time_s / inertia_kg_m2
    a = math.exp(-x)
    # (1 - a) / B = Ts / J * (1 - e^-x) / x: no division by a tiny B.
    gain = sample_time_s / inertia_kg_m2 * _one_minus_exp_over_x(x)
    return DiscretePlant(a, torque_constant_nm * gain, -load_torque_nm * gain)


# estimates are noisy and a datasheet's ranges approximate: a motor within this share of
# each range counts as within it
RANGE_MARGIN = 0.1


@dataclass(frozen=True, slots=True)
class PhysicalRanges:
    """Prior ranges of the continuous motor (SI units), whatever the sample time."""

    inertia_kg_m2: tuple[float, float]
    viscous_friction_nm_s: tuple[float, float]
    torque_constant_nm: tuple[float, float]
    load_torque_nm: tuple[float, float]

    def box(self, sample_time_s: float) -> ParameterBox:
        return box_from_physical_ranges(
            self.inertia_kg_m2,
            self.viscous_friction_nm_s,
            self.torque_constant_nm,
            self.load_torque_nm,
            sample_time_s,
        )

    def realizes(
        self, plant: DiscretePlant, sample_time_s: float, margin: float = RANGE_MARGIN
    ) -> bool:
        """Whether some motor within the ranges has this (a, b, d): ``RealizableCheck``
        (build that once where it is asked every sample)."""
        return RealizableCheck(self, sample_time_s, margin)(*plant)

    def middle(self) -> tuple[float, float, float, float]:
        """A motor in the middle of the ranges: the geometric mean of the inertia's and the
        torque constant's (scales), the midpoint of the friction's and the load's."""
        j, bf, kt, tl = (
            self.inertia_kg_m2,
            self.viscous_friction_nm_s,
            self.torque_constant_nm,
            self.load_torque_nm,
        )
        return (
            math.sqrt(j[0] * j[1]),
            0.5 * (bf[0] + bf[1]),
            math.sqrt(kt[0] * kt[1]),
            0.5 * (tl[0] + tl[1]),
        )


def _per_inertia(a: float, sample_time_s: float) -> tuple[float, float]:
    """B/J in 1/s from a, and the factor that turns b (or -d) into Kt/J (or load/J): the
    ZOH's b is Kt/J Ts (1 - e^-x) / x with x = B Ts / J.  Both infinite for a <= 0."""
    if a <= 0.0:
        return math.inf, math.inf
    x = -math.log(a)
    return x / sample_time_s, 1.0 / (sample_time_s * _one_minus_exp_over_x(x))


def _widened(r: tuple[float, float], margin: float) -> tuple[float, float]:
    """A range widened by ``margin`` of each end's size."""
    return r[0] - margin * abs(r[0]), r[1] + margin * abs(r[1])


def _narrowed(lo: float, hi: float, new_lo: float, new_hi: float) -> tuple[float, float]:
    """[lo, hi] intersected with [new_lo, new_hi] (empty if lo > hi)."""
    return (new_lo if new_lo > lo else lo), (new_hi if new_hi < hi else hi)


class RealizableCheck:
    """Whether some motor within ``PhysicalRanges`` (each range widened by ``margin`` of
    itself) has an (a, b, d) at one sample time.  The box of (a, b, d) holds every such
    motor but also its corners' mixtures: a fast pole with a strong torque constant that
    no inertia in range gives both of.  Only ratios to the inertia are identifiable (B/J
    from a, Kt/J and load/J from b and d), so this asks whether one inertia puts all three
    parameters within their ranges.  The widened ranges are worked out once (it is asked
    every sample)."""

    __slots__ = ("_inertia", "_kt", "_load", "_ts", "_viscous")

    def __init__(
        self, ranges: PhysicalRanges, sample_time_s: float, margin: float = RANGE_MARGIN
    ) -> None:
        if not sample_time_s > 0.0:
            raise ValueError(f"sample time must be > 0 s, got {sample_time_s!r}")
        lo, hi = ranges.inertia_kg_m2
        self._inertia = (lo / (1.0 + margin), hi * (1.0 + margin))
        self._viscous = _widened(ranges.viscous_friction_nm_s, margin)
        self._kt = _widened(ranges.torque_constant_nm, margin)
        self._load = _widened(ranges.load_torque_nm, margin)
        self._ts = sample_time_s

    def __call__(self, a: float, b: float, d: float) -> bool:
        if not (0.0 < a < 1.0 and b > 0.0):
            return False
        friction, per_unit = _per_inertia(a, self._ts)  # B/J; Kt/J = b per_unit
        lo, hi = self._inertia
        # J = value / ratio for each value of a range (B/J and Kt/J are > 0 here); the
        # bounds as conditionals, not max() and min(): this runs every sample
        v_lo, v_hi = self._viscous
        lo, hi = _narrowed(lo, hi, v_lo / friction, v_hi / friction)
        kt_j = b * per_unit
        k_lo, k_hi = self._kt
        lo, hi = _narrowed(lo, hi, k_lo / kt_j, k_hi / kt_j)
        load_j = -d * per_unit
        l_lo, l_hi = self._load
        if load_j > 0.0:
            lo, hi = _narrowed(lo, hi, l_lo / load_j, l_hi / load_j)
        elif load_j < 0.0:
            lo, hi = _narrowed(lo, hi, l_hi / load_j, l_lo / load_j)
        elif not l_lo <= 0.0 <= l_hi:
            return False
        return lo <= hi


def resample(theta: DiscretePlant, from_s: float, to_s: float) -> DiscretePlant:
    """The same motor's (a, b, d) at another sample time (exact for the ZOH model: a is
    exp(-B Ts / J), b and d are their continuous gains times (1 - a))."""
    a, b, d = theta
    if not (from_s > 0.0 and to_s > 0.0):
        raise ValueError(f"sample times must be > 0 s, got {from_s!r} and {to_s!r}")
    if a <= 0.0:
        raise ValueError(f"a must be > 0 to resample, got {a!r}")
    r = to_s / from_s
    log_a = math.log(a)  # -B Ts / J
    a_to = math.exp(r * log_a)
    # (1 - a^r) / (1 - a) without the cancellation of 1 - a near a = 1
    scale = r if log_a == 0.0 else math.expm1(r * log_a) / math.expm1(log_a)
    return DiscretePlant(a_to, b * scale, d * scale)


def implied_motor(box: ParameterBox, sample_time_s: float) -> str:
    """What a box of (a, b, d) means at one sample time, as the continuous motor's ratios
    (only ratios to the inertia are identifiable): B/J in 1/s from a, Kt/J in rad/s^2 per
    command unit and load/J in rad/s^2 from b and d (at the box's a extremes)."""
    f_lo, lo = _per_inertia(box.a_max, sample_time_s)
    f_hi, hi = _per_inertia(box.a_min, sample_time_s)
    return (
        f"B/J {f_lo:.4g} to {f_hi:.4g} "
        f"1/s, Kt/J {box.b_min * lo:.4g} to {box.b_max * hi:.4g} rad/s^2 per unit, "
        f"load/J {-box.d_max * (hi if box.d_max > 0 else lo):.4g} to "
        f"{-box.d_min * (hi if box.d_min < 0 else lo):.4g} rad/s^2"
    )


def box_from_physical_ranges(
    inertia_kg_m2: tuple[float, float],
    viscous_friction_nm_s: tuple[float, float],
    torque_constant_nm: tuple[float, float],
    load_torque_nm: tuple[float, float],
    sample_time_s: float,
) -> ParameterBox:
    """The smallest box holding the ZOH (a, b, d) of every motor in the given ranges.

    Each of a, b, d is monotone in each physical parameter with the others held
    (a rises with J and falls with B; b rises with Kt and falls with J and B;
    d is linear in tau_L and its magnitude falls with J and B), so its extremes
    over the box of ranges lie at the 16 corners.
    """
    corners = [
        discretize(j, bf, kt, tl, sample_time_s)
        for j, bf, kt, tl in itertools.product(
            inertia_kg_m2, viscous_friction_nm_s, torque_constant_nm, load_torque_nm
        )
    ]
    a_values = [c.a for c in corners]
    b_values = [c.b for c in corners]
    d_values = [c.d for c in corners]
    return ParameterBox(
        min(a_values), max(a_values), min(b_values), max(b_values), min(d_values), max(d_values)
    )
