"""Online estimators of theta = [a, b, d] for y[k+1] = a y[k] + b u[k-n] + d.

Each estimator is a small object holding only its own state.  It is fed one
regression at a time, ``update(y, u, y_next)``: ``y`` the measured velocity of
sample k, ``u`` the input that actually acted over [t_k, t_k+1) (saturated,
rate-limited and delayed: u[k-n]), ``y_next`` the measured velocity of sample
k+1.  It returns the a-priori prediction error and whether it adapted.
No I/O, no clock: the caller decides when a regression is complete.
"""

from __future__ import annotations

from typing import Protocol

from drivectl.core.zoh import DiscretePlant, ParameterBox
from drivectl.fast import finite


class Estimator(Protocol):
    """The seam for estimator kinds (``estimator.kind`` in the drive config)."""

    a: float
    b: float
    d: float
    frozen: bool

    def update(self, y: float, u: float, y_next: float) -> tuple[float, bool]: ...

    def reset(self, theta: DiscretePlant) -> None: ...

    def copy(self) -> Estimator:
        """An independent estimator in the same state (settings, estimates, frozen)."""
        ...

    @property
    def theta(self) -> DiscretePlant: ...

    @property
    def projected(self) -> bool:
        """Did the last step that adapted want to leave the box (its projection acted)?
        What the supervisor's bound-contact monitor watches."""
        ...


class NormalizedGradient:
    """The lesson's normalized-gradient law with box projection and a dead zone.

        eps = y_next - theta^T psi,   psi = [y, u, 1]
        m   = delta + psi^T psi
        theta <- Proj_Omega(theta + gamma psi eps / m)   if |eps| > eps_0

    With 0 < gamma < 2 and delta > 0 the unprojected step lowers
    |theta_true - theta|^2 by at least gamma (2 - gamma) eps^2 / m (noise-free).
    """

    __slots__ = ("a", "b", "box", "d", "dead_zone", "frozen", "gain", "normalization", "projected")

    def __init__(
        self,
        gain: float,
        normalization: float,
        dead_zone: float,
        box: ParameterBox,
        initial: DiscretePlant,
    ) -> None:
        if not 0.0 < gain < 2.0:
            raise ValueError(f"gain must be in (0, 2), got {gain!r}")
        if not normalization > 0.0:
            raise ValueError(f"normalization must be > 0, got {normalization!r}")
        if not dead_zone >= 0.0:
            raise ValueError(f"dead zone must be >= 0, got {dead_zone!r}")
        if not box.contains(*initial):
            raise ValueError(f"initial estimate {tuple(initial)!r} lies outside the bounds")
        self.gain = gain
        self.normalization = normalization
        self.dead_zone = dead_zone
        self.box = box
        self.a, self.b, self.d = initial
        self.frozen = False
        self.projected = False

    @property
    def theta(self) -> DiscretePlant:
        return DiscretePlant(self.a, self.b, self.d)

    def reset(self, theta: DiscretePlant) -> None:
        self.a, self.b, self.d = self.box.project(*theta)
        self.projected = False  # set, not pushed there by the data

    def copy(self) -> NormalizedGradient:
        twin = NormalizedGradient(
            self.gain, self.normalization, self.dead_zone, self.box, self.theta
        )
        twin.frozen = self.frozen
        return twin

    def update(self, y: float, u: float, y_next: float) -> tuple[float, bool]:
        a = self.a
        b = self.b
        d = self.d
        eps = y_next - (a * y + b * u + d)
        if self.frozen or not abs(eps) > self.dead_zone or not finite(eps):
            return eps, False
        step = self.gain * (eps / (self.normalization + y * y + u * u + 1.0))
        check = step * (abs(y) + abs(u) + 1.0)
        if not finite(check):
            return eps, False  # absurd inputs (the codec rejects them first): never NaN
        box = self.box
        a += step * y
        b += step * u
        d += step
        self.projected = not (
            box.a_min <= a <= box.a_max
            and box.b_min <= b <= box.b_max
            and box.d_min <= d <= box.d_max
        )
        self.a = box.a_min if a < box.a_min else (box.a_max if a > box.a_max else a)
        self.b = box.b_min if b < box.b_min else (box.b_max if b > box.b_max else b)
        self.d = box.d_min if d < box.d_min else (box.d_max if d > box.d_max else d)
        return eps, True
