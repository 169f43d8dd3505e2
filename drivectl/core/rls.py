"""Recursive least squares for theta = [a, b, d] of y[k+1] = a y[k] + b u[k-n] + d.

The same regression as the normalized gradient (``update(y, u, y_next)``, psi = [y, u, 1],
the same box), with what keeps least squares healthy in a control loop that is often not
excited:

- no dead zone: least squares averages zero-mean noise instead of ignoring small errors,
  and a dead zone's bias is what limits the tracking (an error of up to the dead zone
  at every sample, accumulated by the reference model's pole, e = eps / (1 - a_m));
  ``dead_zone`` serves as the prior of the noise level instead;
- directional forgetting with factor ``forgetting`` (memory Ts / (1 - forgetting)):
  old information is forgotten only along the regressor that brings new information,
  so P does not wind up in the directions a constant speed leaves unexcited;
- bounded covariance: trace(P) never exceeds its initial value ``trace_max`` (a uniform
  rescale when it would, which keeps P's shape), and never falls below ``trace_min``
  (a floor on alertness, added along the initial covariance's shape);
- change detection on the prediction error, the a-priori error against its predicted
  spread sigma^2 (1 + psi' P psi): one error above ``detect_z2`` times it (10 sigma), or a
  short average of eps^2 above ``POWER_Z2`` times it (3 sigma RMS over about 5 samples:
  a small load step, an inertia change under a moving reference), means the plant moved.
  P then gets a jump's prior spread added (``JUMP_A/B/D`` of each box width; the
  estimate before the jump is the prior mean) and nothing is detected for
  ``HOLDOFF_SAMPLES``; sigma^2 is learnt online (a slow average of eps^2, each sample's
  share capped, floored at a tenth of the dead zone's scale);
- projection onto the box in the metric of P^-1: a coordinate put on its bound moves
  the other two along their correlation with it, so the estimate stays on what the
  data say (a plain clip, with a large P, drove it into a corner of the box on
  unexcited data); P is left as it was;
- numerics: the gain's denominator is 1 + beta psi' P psi = forgetting (1 + psi' P psi)
  > 0; P stays symmetric by construction, its trace bounded above and below, and it is
  reset if it ever stops being positive definite.

P is 3x3 symmetric, stored as its six upper entries [p00 p01 p02 p11 p12 p22].
"""

from __future__ import annotations

import math

from drivectl.core.zoh import DiscretePlant, ParameterBox

POWER_RATE = 0.2  # the short average's weight of a new eps^2 (memory about 5 samples)
POWER_Z2 = 9.0  # its threshold: an RMS error of 3 sigma over those samples
JUMP_A, JUMP_B, JUMP_D = 0.1, 0.3, 0.3  # a jump's prior spread: shares of the box widths
HOLDOFF_SAMPLES = 10  # after a detected jump, none for this many samples
TRACE_FLOOR = 1e-7  # the least trace(P), relative to the initial one
PRIOR_WEIGHT = 1e-4  # the initial guess counts as this fraction of one sample's information


class RecursiveLeastSquares:
    __slots__ = (
        "_calm",
        "_p",
        "_p0",
        "_power",
        "_sigma2",
        "_sigma2_floor",
        "_suspect",
        "a",
        "b",
        "box",
        "changes",
        "d",
        "dead_zone",
        "detect_samples",
        "detect_z2",
        "forgetting",
        "frozen",
        "trace_max",
        "trace_min",
    )

    def __init__(
        self,
        forgetting: float,
        dead_zone: float,
        box: ParameterBox,
        initial: DiscretePlant,
        initial_covariance: tuple[float, float, float],
        *,
        detect_z2: float = 100.0,
        detect_samples: int = 1,
        noise_std: float | None = None,
    ) -> None:
        if not 0.0 < forgetting <= 1.0:
            raise ValueError(f"forgetting must be in (0, 1], got {forgetting!r}")
        if not dead_zone >= 0.0:
            raise ValueError(f"dead zone must be >= 0, got {dead_zone!r}")
        if not all(p > 0.0 and math.isfinite(p) for p in initial_covariance):
            raise ValueError(f"initial covariance must be > 0, got {initial_covariance!r}")
        if not box.contains(*initial):
            raise ValueError(f"initial estimate {tuple(initial)!r} lies outside the bounds")
        if detect_samples < 1 or not detect_z2 > 0.0:
            raise ValueError("change detection needs detect_z2 > 0 and detect_samples >= 1")
        self.forgetting = forgetting
        self.dead_zone = dead_zone
        self.box = box
        self.a, self.b, self.d = initial
        pa, pb, pd = initial_covariance
        self._p0 = [pa, 0.0, 0.0, pb, 0.0, pd]
        self._p = list(self._p0)
        self.trace_max = pa + pb + pd
        self.trace_min = TRACE_FLOOR * self.trace_max
        self.detect_z2 = detect_z2
        self.detect_samples = detect_samples
        # the measurement noise: a floor from the dead zone (set just above the noise)
        prior = dead_zone if dead_zone > 0.0 else 0.01  # rad/s: the noise scale's prior
        self._sigma2_floor = (prior / 10.0) ** 2 if noise_std is None else noise_std**2
        self._sigma2 = prior**2 if noise_std is None else noise_std**2
        self._suspect = 0  # samples in a row with an improbable error
        self._power = 0.0  # a short average of eps^2
        self._calm = HOLDOFF_SAMPLES  # samples since the last detected jump
        self.changes = 0  # plant jumps detected
        self.frozen = False

    @property
    def theta(self) -> DiscretePlant:
        return DiscretePlant(self.a, self.b, self.d)

    @property
    def covariance(self) -> list[float]:
        """P as [p00 p01 p02 p11 p12 p22] (a copy)."""
        return list(self._p)

    def reset(self, theta: DiscretePlant) -> None:
        """New estimates (projected onto the box); the covariance as it was at the start."""
        self.a, self.b, self.d = self.box.project(*theta)
        self._p = list(self._p0)
        self._suspect = 0

    def copy(self) -> RecursiveLeastSquares:
        twin = RecursiveLeastSquares(
            self.forgetting,
            self.dead_zone,
            self.box,
            self.theta,
            (self._p0[0], self._p0[3], self._p0[5]),
            detect_z2=self.detect_z2,
            detect_samples=self.detect_samples,
        )
        twin._p = list(self._p)
        twin._sigma2 = self._sigma2
        twin._sigma2_floor = self._sigma2_floor
        twin.frozen = self.frozen
        return twin

    def update(self, y: float, u: float, y_next: float) -> tuple[float, bool]:
        a = self.a
        b = self.b
        d = self.d
        eps = y_next - (a * y + b * u + d)
        if self.frozen or eps - eps != 0.0 or y - y != 0.0 or u - u != 0.0:
            return eps, False
        p00, p01, p02, p11, p12, p22 = self._p
        # P psi, psi = [y, u, 1]
        g0 = p00 * y + p01 * u + p02
        g1 = p01 * y + p11 * u + p12
        g2 = p02 * y + p12 * u + p22
        r = y * g0 + u * g1 + g2  # psi' P psi >= 0
        # change detection: is this error improbable for the model and its uncertainty?
        eps2 = eps * eps
        sigma2 = self._sigma2
        # and persistent moderate errors: a short average of eps^2 far above the noise
        # (a small load step, a gradual change of inertia under a moving reference)
        power = self._power + POWER_RATE * (eps2 - self._power)
        self._power = power
        if self._calm < HOLDOFF_SAMPLES:
            self._suspect = 0  # just after a jump: let the estimate settle first
            self._calm += 1
        elif (
            eps2 > self.detect_z2 * sigma2 * (1.0 + r) and abs(eps) > self.dead_zone
        ) or power > POWER_Z2 * sigma2 * (1.0 + r):
            self._suspect += 1
            if self._suspect >= self.detect_samples:
                self._p = self._after_jump()  # the plant jumped: forget what P knew
                self._suspect = 0
                self._calm = 0
                self._power = 0.0
                self.changes += 1
                p00, p01, p02, p11, p12, p22 = self._p
                g0 = p00 * y + p01 * u + p02
                g1 = p01 * y + p11 * u + p12
                g2 = p02 * y + p12 * u + p22
                r = y * g0 + u * g1 + g2
        else:
            self._suspect = 0
            self._calm += 1
        # the noise level: a slow average (about 100 samples) of eps^2, each sample's share
        # capped at 25 sigma^2 so that a jump cannot hide itself by inflating it at once
        self._sigma2 = max(self._sigma2_floor, sigma2 + 0.01 * (min(eps2, 25.0 * sigma2) - sigma2))
        # directional forgetting (Bittanti, Bolzern, Campi 1990): the information matrix
        # P^-1 gains beta psi psi', beta = lam - (1 - lam) / r: old information is forgotten
        # only along psi, the excited direction, never where nothing excites (no windup)
        lam = self.forgetting
        beta = lam - (1.0 - lam) / r if r > 1e-12 else 1.0
        s = 1.0 + beta * r  # = lam (1 + r) >= lam > 0: no division by a tiny number
        c = beta / s
        a += g0 * eps / s
        b += g1 * eps / s
        d += g2 * eps / s
        p00 -= c * g0 * g0  # P <- P - beta P psi psi' P / (1 + beta r): symmetric
        p01 -= c * g0 * g1
        p02 -= c * g0 * g2
        p11 -= c * g1 * g1
        p12 -= c * g1 * g2
        p22 -= c * g2 * g2
        trace = p00 + p11 + p22
        if not (trace > 0.0 and p00 > 0.0 and p11 > 0.0 and p22 > 0.0) or trace != trace:
            p00, p01, p02, p11, p12, p22 = self._p0  # lost definiteness: start over
        elif trace > self.trace_max:
            scale = self.trace_max / trace
            p00 *= scale
            p01 *= scale
            p02 *= scale
            p11 *= scale
            p12 *= scale
            p22 *= scale
        elif trace < self.trace_min:
            # along the initial covariance's shape (the identity would be badly scaled:
            # the regressors differ by orders of magnitude)
            share = (self.trace_min - trace) / self.trace_max
            p0 = self._p0
            p00 += share * p0[0]
            p11 += share * p0[3]
            p22 += share * p0[5]
        self._p = [p00, p01, p02, p11, p12, p22]
        if not (a - a == 0.0 and b - b == 0.0 and d - d == 0.0):
            return eps, False  # absurd inputs (the codec rejects them first): never NaN
        box = self.box
        if not (box.a_min <= a <= box.a_max and box.b_min <= b <= box.b_max) or not (
            box.d_min <= d <= box.d_max
        ):
            a, b, d = self._project(a, b, d)
        self.a = box.a_min if a < box.a_min else (box.a_max if a > box.a_max else a)
        self.b = box.b_min if b < box.b_min else (box.b_max if b > box.b_max else b)
        self.d = box.d_min if d < box.d_min else (box.d_max if d > box.d_max else d)
        return eps, True

    def _after_jump(self) -> list[float]:
        """P after a detected jump: P plus the prior spread of a jump (Kalman's way, not a
        reset to the initial P: the estimate before the jump is the prior mean), a share
        of each estimate's box, in the units of P (over the noise variance)."""
        p = self._p
        box, sigma2 = self.box, max(self._sigma2, 1e-12)
        qd = (JUMP_D * (box.d_max - box.d_min) / 2.0) ** 2 / sigma2
        qa = (JUMP_A * (box.a_max - box.a_min) / 2.0) ** 2 / sigma2
        qb = (JUMP_B * (box.b_max - box.b_min) / 2.0) ** 2 / sigma2
        return [p[0] + qa, p[1], p[2], p[3] + qb, p[4], p[5] + qd]

    def _project(self, a: float, b: float, d: float) -> tuple[float, float, float]:
        """Onto the box in the metric of P^-1: a coordinate put on its bound moves the other
        two along their correlation with it (the estimate stays on what the data say);
        P itself is left as it was. At most three passes, then a plain clip."""
        box = self.box
        p = self._p
        rows = ((p[0], p[1], p[2]), (p[1], p[3], p[4]), (p[2], p[4], p[5]))
        lows = (box.a_min, box.b_min, box.d_min)
        highs = (box.a_max, box.b_max, box.d_max)
        theta = [a, b, d]
        fixed = [False, False, False]
        for _ in range(3):
            worst, excess = -1, 0.0
            for i in range(3):
                if fixed[i]:
                    continue
                over = theta[i] - highs[i] if theta[i] > highs[i] else lows[i] - theta[i]
                if over > excess:
                    worst, excess = i, over
            if worst < 0:
                break
            target = highs[worst] if theta[worst] > highs[worst] else lows[worst]
            row = rows[worst]
            pii = row[worst]
            if pii > 0.0:
                step = (target - theta[worst]) / pii
                for j in range(3):
                    if not fixed[j]:
                        theta[j] += row[j] * step
            theta[worst] = target
            fixed[worst] = True
        return theta[0], theta[1], theta[2]


def default_covariance(box: ParameterBox) -> tuple[float, float, float]:
    """The initial (and reset) P: each estimate's box half-width squared, over
    ``PRIOR_WEIGHT``: the first informative samples outweigh the initial guess at once,
    whatever the motor (the box says how far apart the candidates are)."""
    return (
        ((box.a_max - box.a_min) / 2.0) ** 2 / PRIOR_WEIGHT,
        ((box.b_max - box.b_min) / 2.0) ** 2 / PRIOR_WEIGHT,
        ((box.d_max - box.d_min) / 2.0) ** 2 / PRIOR_WEIGHT,
    )
