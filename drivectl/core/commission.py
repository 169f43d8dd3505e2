"""From an identification to a drive config, pure: what ``drivectl identify`` suggests.

- ``estimator.initial``: the fit's (a, b, d), and ``estimator.initial_spread`` its 95 %
  half-widths (rls starts that sure of it, instead of the box's guess);
- ``estimator.bounds``: the motor's ratios to its inertia (B/J and Kt/J, each from the fit's
  95 % interval, widened by a factor; load/J: the measured load times that factor plus a
  share of the torque limit either way) mapped to (a, b, d) at the sample time: the box the
  projection keeps the estimates in while the motor's payload, wear and load change;
- with Coulomb friction fitted (the run went both ways): the estimator's d is the load
  and the friction against the motion together, d + c sign(y), so the box holds the
  load/J widened by Fc/J, rls's initial spread of d is at least |c|, and the steps'
  commands are those of the direction of each;
- ``control.coulomb_friction``: the fitted Coulomb friction in command units, where it
  is judged present (the law adds it against the motion it asks for);
- ``control.input_delay_samples``: the delay the data chose;
- ``estimator.dead_zone``: the noise prior, twice the one-step prediction error's spread
  (rls learns the noise online from there; the dead zone sits just above the noise), not
  where the errors show more than noise (a resonance, a lag, bursts: their spread is the
  misfit's, and a dead zone of it blinds the supervisor's monitors, which scale with it);
- ``reference_model.time_constant``: the fastest the torque limit can follow on the speed
  steps asked for, the first command of every step within ``headroom`` of the limit (the
  rest left for the estimates' error and the load's changes); None when the limit cannot
  even hold the top speed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

from drivectl.core.identify import Identification
from drivectl.core.law import friction_sign
from drivectl.core.reference import ReferenceProfile
from drivectl.core.zoh import DiscretePlant, ParameterBox, box_from_physical_ranges

RATIO_FACTOR = 4.0  # B/J and Kt/J within [x / 4, 4 x] of the interval's ends
LOAD_SHARE = 0.25  # load/J: 4x the measured, plus a load of 25 % of the torque limit
HEADROOM = 0.7  # the first command of the largest step within 70 % of the torque limit
NOISE_FACTOR = 2.0  # the dead zone: twice the prediction error's spread

Step = tuple[float, float]  # (from, to), rad/s


class Ranges(NamedTuple):
    """The motor's ratios to its inertia the bounds hold."""

    friction_per_inertia_1_s: tuple[float, float]
    torque_constant_per_inertia: tuple[float, float]
    load_per_inertia_rad_s2: tuple[float, float]


class Suggestion(NamedTuple):
    initial: DiscretePlant
    initial_spread: DiscretePlant
    bounds: ParameterBox
    ranges: Ranges
    input_delay_samples: int
    dead_zone_rad_s: float | None  # None: the errors are more than noise, no prior from them
    time_constant_s: float | None  # None: the torque limit cannot hold the top speed
    steps: tuple[Step, ...]
    sample_time_s: float
    coulomb_friction: float = 0.0  # control.coulomb_friction, command units (0: none)


def ranges(
    found: Identification,
    torque_limit: float,
    factor: float = RATIO_FACTOR,
    load_share: float = LOAD_SHARE,
) -> Ranges:
    """The ratios' ranges: the fit's 95 % intervals widened by ``factor``."""
    best = found.best
    ts = found.sample_time_s
    ha, hb, _ = best.half_width_95
    ratios = found.ratios

    def friction(a: float) -> float:  # B/J of an a (none for a >= 1)
        return max(0.0, -math.log(a) / ts) if a > 0.0 else math.inf

    f_lo = friction(best.a + ha) / factor
    # (a fit at a >= 1 within its interval, no friction seen: up to the interval's width in
    # B/J, as a box of no width in a holds no motor's change)
    f_hi = max(friction(max(best.a - ha, 1e-12)), ha / ts) * factor
    kt = ratios.torque_constant_per_inertia
    rel_b = hb / abs(best.b) if best.b else 1.0
    k_lo = kt * max(1.0 - rel_b, 1e-3) / factor
    k_hi = kt * (1.0 + rel_b) * factor
    coulomb = ratios.coulomb_per_inertia_rad_s2
    load = abs(ratios.load_per_inertia_rad_s2) + (abs(coulomb) if math.isfinite(coulomb) else 0.0)
    load = load * factor + load_share * kt * torque_limit
    return Ranges((f_lo, f_hi), (k_lo, k_hi), (-load, load))


def bounds(r: Ranges, sample_time_s: float) -> ParameterBox:
    """The (a, b, d) box of every motor in the ranges (ratios: a motor of unit inertia)."""
    return box_from_physical_ranges(
        (1.0, 1.0),
        r.friction_per_inertia_1_s,
        r.torque_constant_per_inertia,
        r.load_per_inertia_rad_s2,
        sample_time_s,
    )


def steps_of(profile: ReferenceProfile, sample_time_s: float) -> tuple[Step, ...]:
    """The jumps of a reference profile: from rest to its start, and at each boundary
    between segments (a ramp's or a sine's own motion is no step)."""
    steps: list[Step] = []
    previous = 0.0
    start = 0.0
    for seg in profile.segments:
        first = seg.shape.at(0.0, seg.until_s - start)
        if abs(first - previous) > 1e-9:
            steps.append((previous, first))
        length = seg.until_s - start
        if not math.isfinite(length):
            break
        previous = seg.shape.at(length, length)
        start = seg.until_s
    return tuple(steps)


def fastest_time_constant(
    theta: DiscretePlant,
    sample_time_s: float,
    torque_limit: float,
    steps: Sequence[Step],
    headroom: float = HEADROOM,
    coulomb: float = 0.0,
) -> float | None:
    """The smallest reference-model time constant whose certainty-equivalent command stays
    within ``headroom`` of the torque limit on every step: the law's first command of a step
    from w0 by D is ((1 - a) w0 - d + (1 - a_m) D) / b, and it shrinks from there while the
    model is faster than the motor (the steady command at the step's end is checked on its
    own; ``coulomb``: the fit's c, d + c sign(w) where the motor turns).  None: some step's
    end speed needs more than that torque to hold."""
    a, b, d0 = theta
    if not steps:
        return None
    room = headroom * torque_limit * b
    share = 1.0  # 1 - a_m: the model's share of the step per sample
    for w0, w1 in steps:
        hold = (1.0 - a) * w1 - d0 - coulomb * friction_sign(w1)
        if abs(hold) > room:
            return None
        lean = (1.0 - a) * w0 - d0 - coulomb * friction_sign(w0)
        jump = w1 - w0
        free = room - lean if jump > 0.0 else room + lean
        share = min(share, free / abs(jump))
    if share <= 0.0:
        return None
    if share >= 1.0:
        return sample_time_s  # (every step within reach in one sample: the floor)
    return -sample_time_s / math.log(1.0 - share)


def suggest(
    found: Identification,
    torque_limit: float,
    steps: Sequence[Step],
    factor: float = RATIO_FACTOR,
    headroom: float = HEADROOM,
    compensate: bool = False,
    noise_seen: bool = True,
) -> Suggestion:
    """``compensate``: the fit's Coulomb friction is judged present (``core.diagnose``):
    suggest that the law compensate it; ``noise_seen`` False: the fit's errors are more
    than noise (``Lacks.not_noise``), no dead zone from their spread."""
    best = found.best
    ts = found.sample_time_s
    r = ranges(found, torque_limit, factor)
    box = bounds(r, ts)
    theta = DiscretePlant(best.a, best.b, best.d)
    c = best.c if math.isfinite(best.c) else 0.0
    ha, hb, hd = best.half_width_95
    spread = DiscretePlant(max(ha, 1e-12), max(hb, 1e-12), max(hd, abs(c), 1e-12))
    return Suggestion(
        box.project(*theta),
        spread,
        box,
        r,
        best.delay_samples,
        NOISE_FACTOR * best.residual_std if noise_seen else None,
        fastest_time_constant(theta, ts, torque_limit, steps, headroom, c),
        tuple(steps),
        ts,
        best.coulomb_torque if compensate else 0.0,
    )
