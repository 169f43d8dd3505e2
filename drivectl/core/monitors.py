"""Monitors of the safety supervisor: windowed statistics over samples, pure.

Windows are in samples (the caller converts seconds with the sample time).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from drivectl.core.zoh import ParameterBox


class WindowedRms:
    """RMS of the last ``n`` finite values."""

    __slots__ = ("_sum", "_values")

    def __init__(self, n: int) -> None:
        self._values: deque[float] = deque(maxlen=max(1, n))
        self._sum = 0.0

    def add(self, x: float) -> float:
        if x - x != 0.0:  # nan or inf: not a residual sample
            return self.rms
        if len(self._values) == self._values.maxlen:
            self._sum -= self._values[0] ** 2
        self._values.append(x)
        self._sum += x * x
        return self.rms

    @property
    def full(self) -> bool:
        return len(self._values) == self._values.maxlen

    @property
    def rms(self) -> float:
        return math.sqrt(max(self._sum, 0.0) / len(self._values)) if self._values else 0.0


class WindowedShare:
    """The share of the last ``n`` flags that were true."""

    __slots__ = ("_flags", "_true")

    def __init__(self, n: int) -> None:
        self._flags: deque[bool] = deque(maxlen=max(1, n))
        self._true = 0

    def add(self, flag: bool) -> float:
        if len(self._flags) == self._flags.maxlen:
            self._true -= self._flags[0]
        self._flags.append(flag)
        self._true += flag
        return self._true / len(self._flags)


class EventRate:
    """Counts events inside a sliding time window."""

    __slots__ = ("_times", "window_s")

    def __init__(self, window_s: float) -> None:
        self.window_s = window_s
        self._times: deque[float] = deque()

    def add(self, t_s: float, count: int = 1) -> int:
        for _ in range(count):
            self._times.append(t_s)
        return self.count(t_s)

    def count(self, t_s: float) -> int:
        while self._times and self._times[0] <= t_s - self.window_s:
            self._times.popleft()
        return len(self._times)


def smallest_eigenvalue_3x3(g: list[float]) -> float:
    """The smallest eigenvalue of a symmetric 3x3 matrix [g00 g01 g02 g11 g12 g22] (closed form)."""
    a, b, c, d, e, f = g  # [[a b c] [b d e] [c e f]]
    p1 = b * b + c * c + e * e
    q = (a + d + f) / 3.0
    if p1 <= 1e-30 * max(1.0, q * q):
        return min(a, d, f)
    p2 = (a - q) ** 2 + (d - q) ** 2 + (f - q) ** 2 + 2.0 * p1
    p = math.sqrt(p2 / 6.0)
    if p == 0.0:
        return q
    # B = (A - q I) / p; r = det(B) / 2
    ba, bd, bf = (a - q) / p, (d - q) / p, (f - q) / p
    bb, bc, be = b / p, c / p, e / p
    det = ba * (bd * bf - be * be) - bb * (bb * bf - be * bc) + bc * (bb * be - bd * bc)
    r = max(-1.0, min(1.0, det / 2.0))
    phi = math.acos(r) / 3.0
    return q + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)


class Excitation:
    """The windowed information matrix sum psi psi^T, psi = [y, u, 1], and its least eigenvalue."""

    __slots__ = ("_g", "_psi")

    def __init__(self, n: int) -> None:
        self._psi: deque[tuple[float, float]] = deque(maxlen=max(1, n))
        self._g = [0.0] * 6

    def add(self, y: float, u: float) -> None:
        if y - y != 0.0 or u - u != 0.0:
            return
        g = self._g
        if len(self._psi) == self._psi.maxlen:
            oy, ou = self._psi[0]
            g[0] -= oy * oy
            g[1] -= oy * ou
            g[2] -= oy
            g[3] -= ou * ou
            g[4] -= ou
            g[5] -= 1.0
        self._psi.append((y, u))
        g[0] += y * y
        g[1] += y * u
        g[2] += y
        g[3] += u * u
        g[4] += u
        g[5] += 1.0

    def smallest_eigenvalue(self) -> float:
        return smallest_eigenvalue_3x3(self._g) if self._psi else 0.0


@dataclass(frozen=True, slots=True)
class BoundContact:
    """How long each estimate has been pinned at a face of the box (in samples)."""

    box: ParameterBox
    tolerance: float = 1e-9

    def pinned(self, a: float, b: float, d: float) -> bool:
        box, tol = self.box, self.tolerance
        return (
            abs(a - box.a_min) <= tol
            or abs(a - box.a_max) <= tol
            or abs(b - box.b_min) <= tol
            or abs(b - box.b_max) <= tol
            or abs(d - box.d_min) <= tol
            or abs(d - box.d_max) <= tol
        )
