"""An estimator run on block means: the loop at its sample time, the regression slower.

At a fast sample rate one sample's change of speed is below the encoder's noise and
quantum: the one-step regression y[k+1] = a y[k] + b u[k] + d is ill-conditioned
(a -> 1, b and d -> 0) and its prediction errors, dominated by the measurement noise,
carry little of what tells one model from another (their per-sample difference
shrinks with Ts, the noise does not). ``BlockMeans`` feeds an estimator the means of
``m`` samples instead: with Y_n the mean of y over block n (samples nm .. nm+m-1),
exactly (the zero-order-hold model, each sample of block n+1 m steps after its twin in
block n)

    Y_{n+1} = A Y_n + B U_n + D,   A = a^m,  B = b S,  D = d S,  S = 1 + a + ... + a^(m-1)

where U_n is a weighted mean of the inputs u[nm] .. u[nm+2m-2] (weights from a, summing
to one). The block model is the motor sampled at m Ts, with the measurement noise of a
mean of m samples: the estimator's detectors see what they see at m Ts, and the
errors-in-variables bias of a noisy regressor shrinks with the mean's noise. The law
keeps running at Ts on (a, b, d) = the block model's, converted back.

Values in, values out: no I/O, no clock.  ``update`` returns the one-step prediction
error at Ts (the supervisor's residual), adapting once per block.
"""

from __future__ import annotations

from drivectl.core.estimators import Estimator
from drivectl.core.zoh import DiscretePlant, ParameterBox
from drivectl.fast import finite


def geometric_sum(a: float, m: int) -> float:
    """1 + a + ... + a^(m-1)."""
    if abs(1.0 - a) < 1e-9:
        return m * (1.0 + 0.5 * (m - 1) * (a - 1.0))  # first order about a = 1
    return (1.0 - a**m) / (1.0 - a)


def to_block(theta: DiscretePlant, m: int) -> DiscretePlant:
    """(a, b, d) at Ts -> (A, B, D) at m Ts (the same motor)."""
    a, b, d = theta
    s = geometric_sum(a, m)
    return DiscretePlant(a**m if a > 0.0 else 0.0, b * s, d * s)


def from_block(theta: DiscretePlant, m: int) -> DiscretePlant:
    """(A, B, D) at m Ts -> (a, b, d) at Ts."""
    big_a, big_b, big_d = theta
    a = big_a ** (1.0 / m) if big_a > 0.0 else 0.0
    s = geometric_sum(a, m)
    return DiscretePlant(a, big_b / s, big_d / s)


def block_box(box: ParameterBox, m: int) -> ParameterBox:
    """A box at m Ts holding every model of ``box`` at Ts (B and D grow with a)."""
    a_lo = max(box.a_min, 0.0)
    s_lo, s_hi = geometric_sum(a_lo, m), geometric_sum(box.a_max, m)
    return ParameterBox(
        a_lo**m,
        box.a_max**m,
        box.b_min * (s_lo if box.b_min > 0.0 else s_hi),
        box.b_max * (s_hi if box.b_max > 0.0 else s_lo),
        box.d_min * (s_hi if box.d_min < 0.0 else s_lo),
        box.d_max * (s_hi if box.d_max > 0.0 else s_lo),
    )


class BlockMeans:
    """``inner`` (an estimator of the block model, in the box ``block_box(box, m)`` or a
    finer one) fed with block means of ``m`` samples; (a, b, d) at Ts in ``box``."""

    __slots__ = ("_clipped", "_us", "_ys", "a", "b", "box", "d", "inner", "m")

    def __init__(self, inner: Estimator, m: int, box: ParameterBox) -> None:
        if m < 2:
            raise ValueError(f"a block holds at least 2 samples, got {m!r}")
        self.inner = inner
        self.m = m
        self.box = box
        self._ys: list[float] = []  # y of the last two blocks (the first may be complete)
        self._us: list[float] = []  # the inputs after the first y of _ys
        self.a = self.b = self.d = 0.0
        self._clipped = False
        self._sync()

    def _sync(self) -> None:
        theta = from_block(self.inner.theta, self.m)
        self.a, self.b, self.d = self.box.project(*theta)
        self._clipped = not self.box.contains(*theta)

    @property
    def projected(self) -> bool:
        """The block model's last step left its box, or its (a, b, d) lay outside ours."""
        return self.inner.projected or self._clipped

    @property
    def frozen(self) -> bool:
        return self.inner.frozen

    @frozen.setter
    def frozen(self, value: bool) -> None:
        self.inner.frozen = value

    @property
    def theta(self) -> DiscretePlant:
        return DiscretePlant(self.a, self.b, self.d)

    def reset(self, theta: DiscretePlant) -> None:
        self.inner.reset(to_block(self.box.project(*theta), self.m))
        self._ys.clear()
        self._us.clear()
        self._sync()

    def copy(self) -> BlockMeans:
        twin = BlockMeans(self.inner.copy(), self.m, self.box)
        twin._ys = list(self._ys)
        twin._us = list(self._us)
        return twin

    def update(self, y: float, u: float, y_next: float) -> tuple[float, bool]:
        eps = y_next - (self.a * y + self.b * u + self.d)
        ys = self._ys
        if not (finite(eps) and finite(y) and finite(u)):
            ys.clear()  # a hole in the data: the blocks start anew
            self._us.clear()
            return eps, False
        if not ys or ys[-1] != y:  # the first regression, or one after a gap
            ys.clear()
            self._us.clear()
            ys.append(y)
        self._us.append(u)
        ys.append(y_next)
        m = self.m
        if len(ys) < 2 * m:
            return eps, False
        _, adapted = self.inner.update(sum(ys[:m]) / m, self._block_input(), sum(ys[m:]) / m)
        del ys[:m]
        del self._us[:m]
        self._sync()
        return eps, adapted

    def _block_input(self) -> float:
        """U_n = sum over t of c_t u[t] / (m S), t = 0 .. 2m-2: input u[t] acts in the
        i-th pair of samples (i < m) with weight a^(m-1-j), j = t - i < m, so that
        c_t = a^(m-1-t) + ... + a^(m-1) for t < m, and 1 + a + ... + a^(2m-2-t) after."""
        m = self.m
        a = self.a
        prefix = [0.0]  # prefix[k] = 1 + a + ... + a^(k-1)
        power = 1.0
        for _ in range(m):
            prefix.append(prefix[-1] + power)
            power *= a
        us = self._us
        total = 0.0
        for t in range(m):
            total += (prefix[m] - prefix[m - 1 - t]) * us[t]
        for t in range(m, 2 * m - 1):
            total += prefix[2 * m - 1 - t] * us[t]
        return total / (m * prefix[m])
