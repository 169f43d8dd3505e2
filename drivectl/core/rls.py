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
- change detection on the a-priori prediction error eps against its predicted spread
  sigma^2 (1 + psi' P psi), sigma^2 learnt online (a slow average of eps^2 while no misfit
  is suspected, each sample's share capped): one error above ``DETECT_Z2`` times it (10
  sigma); a short average of eps^2 above ``POWER_Z2`` times it (3 sigma RMS over about 5
  samples: a small load step, an inertia change under a moving reference); a longer
  average of eps above ``BIAS_Z2`` times its own spread without a misfit, learnt (the
  noise of a coarse encoder is coloured): a persistent offset, however small each
  sample's share (at 2 ms an offset of one encoder quantum per sample is a large
  tracking error, e = eps / (1 - a_m)). Nothing is detected for ``HOLDOFF_SAMPLES`` after;
- what a detected jump does (Kalman's way: the estimate before it is the prior mean, P
  gets a jump's prior spread): P gets the spread of a load change alone (d: ``JUMP_D`` of
  its box half-width), the commonest change and the one a constant operating point can
  identify (giving a and b a spread there lets every later load step drive b along the
  unexcited direction to its bound); a twin with the full spread (also ``JUMP_A`` of
  1 - a and ``JUMP_B`` of b: relative changes, as inertia and torque constant make them)
  learns alongside, and takes over once its summed squared errors are ``SWITCH_Z2``
  sigma^2 below (at least ``TRIAL_MIN`` samples), or ``RENEWED_Z2`` below at a renewed
  detection (itself evidence against the load alone); it is dropped after the memory's
  length, or as far behind. Its errors count only where y moves by more than its noise
  (``EXCITE_Z2``): at a constant speed a model with a smaller pole predicts better (less
  of the encoder's noise carried over, the errors-in-variables bias) and would win every
  trial there, physical or not;
- an outlier is not a jump: the 10-sigma error is taken as a jump at once but on
  probation, the law using the mean of the estimates with and without the jump (even
  odds, the jump met halfway); the next sample keeps the better predictor of it, and an
  improbable error later in the hold-off undoes the jump unless the twin predicts it.
  Undone, with this sample improbable too: the sensor has gone bad, and improbable
  samples are not learnt from (``HOLD_SAMPLES`` at most; a change that persists beyond
  that is learnt as it comes, with the full spread). The supervisor's residual monitor
  takes the loop to FALLBACK meanwhile;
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
from drivectl.fast import finite

DETECT_Z2 = 100.0  # one error beyond 10 sigma of its predicted spread: improbable
POWER_RATE = 0.2  # the short average's weight of a new eps^2 (memory about 5 samples)
POWER_Z2 = 9.0  # its threshold: an RMS error of 3 sigma over those samples
BIAS_RATE = 0.05  # the longer average's weight of a new eps (memory about 20 samples)
BIAS_Z2 = 25.0  # its threshold: 5 of its own spread without a misfit
COLOUR_RATE = 0.001  # how fast that spread's ratio to sigma^2 is learnt (1000 samples)
WHITE = BIAS_RATE / (2.0 - BIAS_RATE)  # that spread's variance over sigma^2 for white noise
HOLDOFF_SAMPLES = 10  # after a detected jump, none for this many samples
JUMP_A, JUMP_B, JUMP_D = 0.5, 0.5, 0.3  # a jump's prior spread: of 1 - a, of b, of d's box
SWITCH_Z2 = 25.0  # the twin's advantage in summed squared error, over sigma^2, to take over
TRIAL_MIN = 4  # ... after at least this many samples of its trial
HOLD_SAMPLES = 5  # improbable samples in a row not learnt from (a sensor gone bad), at most
EXCITE_Z2 = 4.0  # the twin's evidence counts where y's spread exceeds this many sigma^2
RENEWED_Z2 = 5.0  # ... and at a renewed detection, this much of it makes the twin take over
KEEP, JUMPED, SKIP = 0, 1, 2  # what the screening of a sample says
TRACE_FLOOR = 1e-7  # the least trace(P), relative to the initial one
DEFAULT_NOISE_PRIOR = 0.01  # rad/s: the noise scale's prior without a dead zone
PRIOR_WEIGHT = 1e-4  # the initial guess counts as this fraction of one sample's information


class RecursiveLeastSquares:
    __slots__ = (
        "_alt",
        "_backup",
        "_bias",
        "_calm",
        "_colour",
        "_evidence",
        "_held",
        "_ja",
        "_jb",
        "_jd",
        "_p",
        "_p0",
        "_power",
        "_probation",
        "_sigma2",
        "_sigma2_floor",
        "_trial",
        "_y_mean",
        "_y_var",
        "a",
        "b",
        "box",
        "changes",
        "d",
        "dead_zone",
        "forgetting",
        "frozen",
        "projected",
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
        start_covariance: tuple[float, ...] | None = None,
    ) -> None:
        """``initial_covariance``: P at the start and after a reset, and its trace the
        bound; ``start_covariance``: P at the start instead, where the initial estimate is
        known better than the box says (drivectl identify's fit), each at most the other's."""
        if not 0.0 < forgetting <= 1.0:
            raise ValueError(f"forgetting must be in (0, 1], got {forgetting!r}")
        if not dead_zone >= 0.0:
            raise ValueError(f"dead zone must be >= 0, got {dead_zone!r}")
        if not all(p > 0.0 and math.isfinite(p) for p in initial_covariance):
            raise ValueError(f"initial covariance must be > 0, got {initial_covariance!r}")
        if not box.contains(*initial):
            raise ValueError(f"initial estimate {tuple(initial)!r} lies outside the bounds")
        self.forgetting = forgetting
        self.dead_zone = dead_zone
        self.box = box
        self.a, self.b, self.d = initial
        pa, pb, pd = initial_covariance
        self._p0 = [pa, 0.0, 0.0, pb, 0.0, pd]
        self._p = list(self._p0)
        if start_covariance is not None:
            pairs = zip(start_covariance, initial_covariance, strict=True)
            sa, sb, sd = (min(s, p) for s, p in pairs)
            if not (sa > 0.0 and sb > 0.0 and sd > 0.0):
                raise ValueError(f"start covariance must be > 0, got {start_covariance!r}")
            self._p = [sa, 0.0, 0.0, sb, 0.0, sd]
        self.trace_max = pa + pb + pd
        self.trace_min = TRACE_FLOOR * self.trace_max
        # the measurement noise: a floor from the dead zone (set just above the noise)
        prior = dead_zone if dead_zone > 0.0 else DEFAULT_NOISE_PRIOR
        self._sigma2_floor = (prior / 10.0) ** 2
        self._sigma2 = prior**2
        self._power = 0.0  # a short average of eps^2
        self._bias = 0.0  # a longer average of eps
        self._colour = WHITE  # its variance without a misfit over sigma^2 (learnt)
        self._alt: RecursiveLeastSquares | None = None  # the full jump's twin, on trial
        self._evidence = 0.0  # sum of eps^2 - eps_alt^2 over the trial, where y moves
        self._trial = 0  # samples of the trial so far
        self._backup: RecursiveLeastSquares | None = None  # before a jump on probation
        self._held = 0  # improbable samples in a row not learnt from
        self._probation = 0  # samples since the jump on probation
        self._y_mean = 0.0  # a short average of y
        self._y_var = 0.0  # and of its spread about it
        self._ja = self._jb = self._jd = 0.0  # the estimates of a jump on probation
        self._calm = HOLDOFF_SAMPLES  # samples since the last detected jump
        self.changes = 0  # plant jumps detected
        self.frozen = False
        self.projected = False  # the last step's estimate lay outside the box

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
        self.projected = False  # set, not pushed there by the data
        self._p = list(self._p0)
        self._alt = None
        self._backup = None
        self._held = 0

    def copy(self) -> RecursiveLeastSquares:
        twin = RecursiveLeastSquares(
            self.forgetting,
            self.dead_zone,
            self.box,
            self.theta,
            (self._p0[0], self._p0[3], self._p0[5]),
        )
        twin._p = list(self._p)
        twin._sigma2 = self._sigma2
        twin._sigma2_floor = self._sigma2_floor
        twin._colour = self._colour
        twin._power = self._power
        twin._bias = self._bias
        twin._y_mean = self._y_mean
        twin._y_var = self._y_var
        twin._calm = self._calm
        twin.changes = self.changes
        twin.frozen = self.frozen
        return twin  # without a trial or a probation of its own

    def update(self, y: float, u: float, y_next: float) -> tuple[float, bool]:
        eps = y_next - (self.a * y + self.b * u + self.d)
        if self.frozen or not (finite(eps) and finite(y) and finite(u)):
            return eps, False
        r = self._spread(y, u)  # psi' P psi >= 0
        sigma2 = self._sigma2
        scale = sigma2 * (1.0 + r)  # the predicted variance of eps
        improbable = eps * eps > DETECT_Z2 * scale and abs(eps) > self.dead_zone
        if improbable or self._backup is not None or self._held > 0:
            screened = self._screen(y, u, y_next, improbable)
        else:
            screened = KEEP  # (the common case, without the call)
        if screened == SKIP:
            return eps, False
        if screened == JUMPED:  # the estimates or P changed: the error against them
            eps = y_next - (self.a * y + self.b * u + self.d)
            r = self._spread(y, u)
            scale = sigma2 * (1.0 + r)
        eps2 = eps * eps
        # each error over its own predicted spread: the noise alone, whatever P was then
        norm2 = eps2 / (1.0 + r)
        # persistent moderate errors: a short average of eps^2 far above the noise (a small
        # load step, a gradual change of inertia under a moving reference), and a longer
        # average of eps: an offset, however small each sample's share (at a fast sample
        # rate an offset of one encoder quantum per sample is a large tracking error)
        power = self._power + POWER_RATE * (norm2 - self._power)
        bias = self._bias + BIAS_RATE * (eps - self._bias)
        self._power = power
        self._bias = bias
        bias2 = bias * bias
        bias_var = self._colour * sigma2 * (1.0 + r)
        if self._calm < HOLDOFF_SAMPLES:
            self._calm += 1  # just after a jump: let the estimate settle first
        elif power > POWER_Z2 * sigma2 or bias2 > BIAS_Z2 * bias_var:
            self._jump(full=False)  # the plant moved
            r = self._spread(y, u)
        else:
            self._calm += 1
        # the noise levels: slow averages (about 100 samples) while no misfit is suspected,
        # each sample's share capped at 9 times (a jump cannot hide itself by inflating them)
        if power < 0.5 * POWER_Z2 * sigma2 and bias2 < BIAS_Z2 * bias_var:
            self._sigma2 = max(
                self._sigma2_floor, sigma2 + 0.01 * (min(norm2, 9.0 * sigma2) - sigma2)
            )
            c = self._colour  # slowly: a misfit must not teach it to ignore itself
            self._colour = c + COLOUR_RATE * (min(bias2 / (sigma2 * (1.0 + r)), 4.0 * c) - c)
        # the regressor's excitation: a short average of y's spread about its short mean
        y_mean = self._y_mean + POWER_RATE * (y - self._y_mean)
        self._y_mean = y_mean
        self._y_var += POWER_RATE * ((y - y_mean) * (y - y_mean) - self._y_var)
        if self._alt is not None and self._trial_step(y, u, y_next, eps2):
            return eps, True  # the twin took over, this sample learnt
        self._learn(y, u, eps, r)
        backup = self._backup
        if backup is not None and self._probation == 0:
            # until the next sample decides, a jump and an outlier are even odds: the
            # estimate the law uses is their mean (a jump is met halfway at once)
            self._ja, self._jb, self._jd = self.a, self.b, self.d
            self.a = 0.5 * (self.a + backup.a)
            self.b = 0.5 * (self.b + backup.b)
            self.d = 0.5 * (self.d + backup.d)
        return eps, True

    def _screen(self, y: float, u: float, y_next: float, improbable: bool) -> int:
        """One improbable error (``DETECT_Z2``, 10 sigma): a jump, taken at once, on
        probation for the hold-off. The next sample picks the best predictor of it: the
        model before (then it was an outlier), the load's jump, or the full jump's twin;
        an improbable error later in the hold-off undoes the jump unless the twin predicts
        it. Undone, and this sample improbable too: the sensor has gone bad, and improbable
        samples are not learnt from, ``HOLD_SAMPLES`` at most (a change that persists beyond
        that is learnt as it comes). KEEP, JUMPED (the estimates or P changed) or SKIP."""
        backup = self._backup
        if backup is not None:
            self._probation += 1
            alt = self._alt
            limit = 2.0 * DETECT_Z2 * self._sigma2  # two samples' noise, 10 sigma
            if self._probation == 1:
                self.a, self.b, self.d = self._ja, self._jb, self._jd  # not the halfway mean
                e_jump = _error(self, y, u, y_next)
                e_old = _error(backup, y, u, y_next)
                e_alt = e_jump if alt is None else _error(alt, y, u, y_next)
                if e_old * e_old < min(e_jump * e_jump, e_alt * e_alt):
                    self._adopt(backup)  # no jump: an outlier, or the sensor gone bad
                    self._backup = None
                    if e_old * e_old > limit:
                        self._held = 1
                        return SKIP
                elif (
                    e_jump * e_jump > limit
                    and e_jump * e_old > 0.0
                    and (e_jump * e_jump < e_old * e_old)
                ):
                    # the jump went the right way, not far enough: a change spread over
                    # two samples (one inside a decimated block): the load's spread again
                    self._p = self._after_jump(full=False)
                    if alt is not None:
                        alt._p = alt._after_jump(full=True)
                    self._probation = 0
                elif alt is not None and e_alt * e_alt < e_jump * e_jump and not alt._at_face():
                    # the full jump's model: a and b moved too (not if one sample pushed it
                    # onto a face of the box: no physical motor there, an overfit)
                    self._adopt(alt)
                return JUMPED
            if improbable:  # the jump's model fails: not a plain jump after all
                self._backup = None
                if alt is not None:
                    e_alt = _error(alt, y, u, y_next)
                    if e_alt * e_alt < limit and not alt._at_face():
                        self._adopt(alt)  # a and b moved too
                        return JUMPED
                self._adopt(backup)  # the sensor gone bad
                self._held = 1
                return SKIP
            if self._probation >= HOLDOFF_SAMPLES:
                self._backup = None  # the jump stands
            return KEEP
        if self._held > 0:
            if not improbable:
                self._held = 0  # the sensor is back
                return KEEP
            self._held += 1
            if self._held <= HOLD_SAMPLES:
                return SKIP
            self._held = 0
            self._jump(full=True)  # no sensor fault goes unnoticed this long: a gross change
            return JUMPED
        if improbable and self._calm >= HOLDOFF_SAMPLES:
            self._backup = self.copy()
            self._probation = 0
            self._jump(full=False)  # this sample is learnt as every sample
            return JUMPED
        return KEEP

    def _trial_step(self, y: float, u: float, y_next: float, eps2: float) -> bool:
        """The trial after a jump: the full jump's twin learns this sample too; it takes
        over (True) once it has predicted better by ``SWITCH_Z2`` sigma^2 of summed squared
        error; it is dropped after the memory's length or as far behind."""
        alt = self._alt
        assert alt is not None
        alt_eps = y_next - (alt.a * y + alt.b * u + alt.d)
        # only where y moves by more than its noise: at a constant speed a model with a
        # smaller pole predicts better (less of y's noise carried over: errors in the
        # variables) and would win every trial there, a physical model or not
        v = self._y_var
        excess = v - EXCITE_Z2 * self._sigma2
        if excess > 0.0:
            self._evidence += (eps2 - alt_eps * alt_eps) * (excess / v)
        alt._learn(y, u, alt_eps, alt._spread(y, u))
        self._trial += 1
        threshold = SWITCH_Z2 * self._sigma2
        if self._evidence > threshold and self._trial >= TRIAL_MIN:
            self._adopt(alt)  # a and b moved too: the data say so
            return True
        if self._trial * (1.0 - self.forgetting) >= 1.0 or self._evidence < -threshold:
            self._alt = None  # the load alone explains the data
        return False

    def _spread(self, y: float, u: float) -> float:
        """psi' P psi for psi = [y, u, 1]."""
        p00, p01, p02, p11, p12, p22 = self._p
        return (
            y * (p00 * y + p01 * u + p02)
            + u * (p01 * y + p11 * u + p12)
            + (p02 * y + p12 * u + p22)
        )

    def _learn(self, y: float, u: float, eps: float, r: float) -> None:
        """One least-squares step on the error eps at psi = [y, u, 1], r = psi' P psi."""
        a = self.a
        b = self.b
        d = self.d
        p00, p01, p02, p11, p12, p22 = self._p
        # P psi
        g0 = p00 * y + p01 * u + p02
        g1 = p01 * y + p11 * u + p12
        g2 = p02 * y + p12 * u + p22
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
        if not (finite(a) and finite(b) and finite(d)):
            return  # absurd inputs (the codec rejects them first): never NaN
        box = self.box
        outside = not (box.a_min <= a <= box.a_max and box.b_min <= b <= box.b_max) or not (
            box.d_min <= d <= box.d_max
        )
        self.projected = outside
        if outside:
            a, b, d = self._project(a, b, d)
        self.a = box.a_min if a < box.a_min else (box.a_max if a > box.a_max else a)
        self.b = box.b_min if b < box.b_min else (box.b_max if b > box.b_max else b)
        self.d = box.d_min if d < box.d_min else (box.d_max if d > box.d_max else d)

    def _jump(self, full: bool) -> None:
        """A detected jump: P gets the load's prior spread and a twin with the full spread
        goes on trial (a trial running goes on, its evidence and all, its twin given the
        spread again, unless its twin has been the better: then the twin takes over and a
        new trial starts); or (``full``) P gets the full spread, no trial."""
        self._calm = 0
        self._power = 0.0
        self._bias = 0.0
        self.changes += 1
        if full:
            self._p = self._after_jump(full=True)
            self._alt = None
            return
        alt = self._alt
        if alt is not None and self._evidence > RENEWED_Z2 * self._sigma2:
            self._adopt(alt)  # detected again, and the twin has been the better: take it
            alt = None
        if alt is None:
            alt = self.copy()
            self._alt = alt
            self._evidence = 0.0
            self._trial = 0
        alt._p = alt._after_jump(full=True)
        self._p = self._after_jump(full=False)

    def _at_face(self) -> bool:
        """Is an estimate within a millionth of the box's width from a face?"""
        box = self.box
        for x, lo, hi in (
            (self.a, box.a_min, box.a_max),
            (self.b, box.b_min, box.b_max),
            (self.d, box.d_min, box.d_max),
        ):
            tol = 1e-6 * (hi - lo)
            if x <= lo + tol or x >= hi - tol:
                return True
        return False

    def _adopt(self, other: RecursiveLeastSquares) -> None:
        self.a, self.b, self.d = other.a, other.b, other.d
        self.projected = other.projected
        self._p = other._p
        self._alt = None

    def _after_jump(self, full: bool) -> list[float]:
        """P plus the prior spread of a jump, in the units of P (over the noise variance):
        d's a share of its box; with ``full`` also a's and b's, relative to 1 - a and b (a
        thousandth of their boxes at least)."""
        p = self._p
        box, sigma2 = self.box, max(self._sigma2, 1e-12)
        qd = (JUMP_D * (box.d_max - box.d_min) / 2.0) ** 2 / sigma2
        qa = (JUMP_A * max(1.0 - self.a, 1e-3 * (box.a_max - box.a_min))) ** 2 / sigma2
        qb = (JUMP_B * max(abs(self.b), 1e-3 * (box.b_max - box.b_min))) ** 2 / sigma2
        if not full:
            return [p[0], p[1], p[2], p[3], p[4], p[5] + qd]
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


def _error(model: RecursiveLeastSquares, y: float, u: float, y_next: float) -> float:
    """That model's a-priori prediction error for the sample."""
    return y_next - (model.a * y + model.b * u + model.d)


def default_covariance(box: ParameterBox) -> tuple[float, float, float]:
    """The initial (and reset) P: each estimate's box half-width squared, over
    ``PRIOR_WEIGHT``: the first informative samples outweigh the initial guess at once,
    whatever the motor (the box says how far apart the candidates are)."""
    return (
        ((box.a_max - box.a_min) / 2.0) ** 2 / PRIOR_WEIGHT,
        ((box.b_max - box.b_min) / 2.0) ** 2 / PRIOR_WEIGHT,
        ((box.d_max - box.d_min) / 2.0) ** 2 / PRIOR_WEIGHT,
    )
