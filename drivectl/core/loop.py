"""One per-sample step of the adaptive velocity loop: the one implementation.

The daemon and the simulator both drive this object.  Per sample k, given the
measured velocity y[k]:

1. ``observe(y[k])`` completes the estimator update of sample k-1 with the
   regression psi[k-1] = [y[k-1], u[k-1-n], 1] -> y[k] (the input that
   actually acted over [t_k-1, t_k)), keeping the lesson's indexing;
2. ``command(y[k], r[k], r[k+n])`` computes u[k] with the predictor law and
   shapes it (rate limit, saturation), advances the reference model and
   returns the command with its diagnostics.

``step`` does both.  The lesson's replica calls them separately because its
code redraws y_meas[k] between the two.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import NamedTuple

from drivectl.core.estimators import Estimator
from drivectl.core.law import certainty_equivalent, friction_sign, predict, shape
from drivectl.core.reference_model import ReferenceModel
from drivectl.fast import finite, new_record


@dataclass(frozen=True, slots=True)
class LoopSettings:
    """The controller's fixed settings, in per-sample form."""

    reference_model: ReferenceModel
    torque_limit: float
    b_floor: float
    input_delay_samples: int = 0
    max_command_step: float = math.inf  # torque rate limit * sample time
    # at rest: no regression where the speed before and after and the reference model's are
    # all within this of zero
    rest_speed: float = 0.0
    # Coulomb friction, in command units: the law adds it in the direction of the speed it
    # asks for, the estimator regresses on the command less the friction against the
    # sample's mean measured speed (each sign smoothed linearly over +-rest_speed); 0: none
    coulomb: float = 0.0

    def __post_init__(self) -> None:
        if not self.torque_limit > 0.0:
            raise ValueError(f"torque limit must be > 0, got {self.torque_limit!r}")
        if not self.b_floor > 0.0:
            raise ValueError(f"b floor must be > 0, got {self.b_floor!r}")
        if self.input_delay_samples < 0:
            raise ValueError(f"input delay must be >= 0 samples, got {self.input_delay_samples!r}")
        if not self.max_command_step > 0.0:
            raise ValueError(f"command step limit must be > 0, got {self.max_command_step!r}")
        if not 0.0 <= self.coulomb < self.torque_limit:
            raise ValueError(f"Coulomb friction must be in [0, torque limit), got {self.coulomb!r}")


class Mode(IntEnum):
    """What the estimator does with each regression (the loop owns it: ``set_mode``)."""

    ADAPT = 0  # learns
    HOLD = 1  # paused while the commands saturate; the law runs on
    FROZEN = 2  # holds its estimates
    BACKGROUND = 3  # holds them, while a copy learns from the same data (``shadow``)


class StepResult(NamedTuple):
    """The command for sample k and what the loop knew when it chose it."""

    command: float  # shaped command u[k] (torque units), to send now
    unshaped: float  # certainty-equivalent command before rate limit and saturation
    applied: float  # u[k-n]: the command acting over [t_k, t_k+1)
    prediction_error: float  # eps[k] = y[k] - y^[k|k-1] (nan before the first regression)
    adapted: bool  # did the estimator move on this sample's regression
    saturated: bool  # was the command clipped by the torque or rate limit
    a_hat: float
    b_hat: float
    d_hat: float
    reference_model: float  # y_m[k]


class AdaptiveLoop:
    """The adaptive loop's state between samples: estimates, sent commands, reference model."""

    __slots__ = (
        "_a_m",
        "_adapted",
        "_b_floor",
        "_b_m",
        "_eps",
        "_fc",
        "_has_regressor",
        "_limit",
        "_max_step",
        "_mode",
        "_n",
        "_rest",
        "_sent",
        "_u_prev",
        "_y_model",
        "_y_prev",
        "estimator",
        "psi_u",
        "psi_y",
        "settings",
        "shadow",
        "shadow_eps",
    )

    def __init__(self, settings: LoopSettings, estimator: Estimator) -> None:
        self.settings = settings
        self.estimator = estimator
        # per-sample constants, unpacked once
        self._a_m, self._b_m = settings.reference_model
        self._b_floor = settings.b_floor
        self._limit = settings.torque_limit
        self._max_step = settings.max_command_step
        self._n = settings.input_delay_samples
        self._rest = settings.rest_speed
        self._fc = settings.coulomb
        # in BACKGROUND: a second estimator fed the same regressions (the supervisor's
        # learner while the fallback controls), and its a-priori error of the last sample
        self.shadow: Estimator | None = None
        self.shadow_eps = math.nan
        self._mode = Mode.FROZEN if estimator.frozen else Mode.ADAPT
        self.reset()

    @property
    def mode(self) -> Mode:
        return self._mode

    def set_mode(self, mode: Mode) -> None:
        """The one writer of the estimator's ``frozen`` and of ``shadow``: BACKGROUND starts
        a learner from the estimator's present state, any other mode ends it."""
        if mode is self._mode:
            return
        self._mode = mode
        self.estimator.frozen = mode is not Mode.ADAPT
        if mode is Mode.BACKGROUND:
            learner = self.estimator.copy()
            learner.frozen = False
            self.shadow = learner
        else:
            self.shadow = None

    def reset(self) -> None:
        """Forget the signal history (not the estimates): as at start-up."""
        # _sent holds u[k-n-1] .. u[k-1]: the oldest is the regressor's input,
        # the rest are the commands sent but not yet applied.
        self._sent = [0.0] * (self._n + 1)
        self._u_prev = 0.0
        self._y_prev = 0.0
        self._y_model = 0.0
        self._has_regressor = False
        self._eps = math.nan
        self._adapted = False
        # the last sample's regressor (y[k-1], u[k-1-n]): what the estimator was given, or
        # would have been at rest (nan before the first): the excitation monitor's input
        self.psi_y = math.nan
        self.psi_u = math.nan

    def override(self, u: float) -> None:
        """The command actually sent for this sample was ``u`` (fallback, stop, torque off):
        the regressor and the predictor must see what the drive got."""
        self._sent[-1] = u
        self._u_prev = u

    def gap(self) -> None:
        """Samples were lost: the pending regression no longer pairs y[k-1] with y[k]."""
        self._has_regressor = False

    @property
    def last_command(self) -> float:
        return self._u_prev

    def observe(self, y: float) -> tuple[float, bool]:
        """Complete the previous sample's regression with the new measurement y[k]."""
        rest = self._rest
        y_prev = self._y_prev
        # at rest, and asked to be (the reference model at rest too): nothing to learn; a
        # motor held by its stiction while the reference moves on is learnt from (the
        # model needs more torque than it thought)
        moving = rest <= 0.0 or abs(y) > rest or abs(y_prev) > rest or abs(self._y_model) > rest
        u = self._sent[0]
        if self._fc and finite(y):
            # the torque that accelerated the motor: less the friction against its motion
            # over the sample (the mean speed's sign: a breakaway's sample moved too)
            u -= self._fc * friction_sign(0.5 * (y_prev + y), rest)
        if self._has_regressor and finite(y):
            self.psi_y = y_prev
            self.psi_u = u
        else:
            self.psi_y = self.psi_u = math.nan
        if self._has_regressor and finite(y) and moving:
            self._eps, self._adapted = self.estimator.update(y_prev, u, y)
            if self.shadow is not None:
                self.shadow_eps = self.shadow.update(y_prev, u, y)[0]
        else:
            self._eps, self._adapted = math.nan, False
            self.shadow_eps = math.nan
        return self._eps, self._adapted

    def command(
        self, y: float, reference: float, reference_ahead: float | None = None
    ) -> StepResult:
        """Choose u[k] from y[k]; ``reference_ahead`` is r[k+n] when the profile is known."""
        est = self.estimator
        a = est.a
        b = est.b
        d = est.d
        sent = self._sent
        fc = self._fc
        if self._n:
            y_pred = predict(y, a, b, d, sent[1:], fc, self._rest)
            applied = sent[1]
        else:
            y_pred = y
            applied = math.nan  # set below: with no delay the new command acts at once
        a_m = self._a_m
        b_m = self._b_m
        target = reference if reference_ahead is None else reference_ahead
        u_ce = certainty_equivalent(y_pred, target, a, b, d, a_m, b_m, self._b_floor)
        if fc:  # the friction at the speed the law asks for
            u_ce += fc * friction_sign(a_m * y_pred + b_m * target, self._rest)
        u = shape(u_ce, self._u_prev, self._limit, self._max_step)
        if not self._n:
            applied = u
        sent.append(u)
        del sent[0]
        self._u_prev = u
        self._y_prev = y
        self._has_regressor = finite(y)
        y_model = self._y_model
        self._y_model = a_m * y_model + b_m * reference
        return new_record(
            StepResult,
            (u, u_ce, applied, self._eps, self._adapted, u != u_ce, a, b, d, y_model),
        )

    def step(self, y: float, reference: float, reference_ahead: float | None = None) -> StepResult:
        self.observe(y)
        return self.command(y, reference, reference_ahead)
