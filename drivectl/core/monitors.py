"""Monitors of the safety supervisor: windowed statistics over samples, pure.

Windows are in samples (the caller converts seconds with the sample time).
"""

from __future__ import annotations

import math
from collections import deque
from operator import mul

from drivectl.core.zoh import ParameterBox
from drivectl.fast import finite


class WindowedRms:
    """RMS of the last ``n`` finite values; ``full`` once ``n`` have been seen.

    A ring of the squares and a running sum, recomputed exactly each time the
    ring wraps so that rounding cannot build up over hours of samples.
    """

    __slots__ = ("_count", "_i", "_squares", "_sum", "full", "rms")

    def __init__(self, n: int) -> None:
        self._squares = [0.0] * max(1, n)
        self._i = 0
        self._count = 0
        self._sum = 0.0
        self.full = False
        self.rms = 0.0

    def add(self, x: float) -> float:
        if not finite(x):  # not a residual sample
            return self.rms
        squares = self._squares
        i = self._i
        x2 = x * x
        self._sum += x2 - squares[i]
        squares[i] = x2
        i += 1
        if i == len(squares):
            i = 0
            self._sum = math.fsum(squares)
            self._count = len(squares)
            self.full = True
        elif not self.full:
            self._count = i
        self._i = i
        rms = math.sqrt(self._sum / self._count) if self._sum > 0.0 else 0.0
        self.rms = rms
        return rms

    @property
    def window_rms(self) -> float:
        """The RMS over the whole window once half of it has been seen, the values not yet
        seen counted as zero (0 before): never above ``rms``, equal to it once ``full`` (a
        threshold on it can act before the window has filled, on evidence already enough)."""
        n = len(self._squares)
        if 2 * self._count < n or not self._sum > 0.0:
            return 0.0
        return math.sqrt(self._sum / n)


class WindowedShare:
    """The share of the last ``n`` flags that were true."""

    __slots__ = ("_count", "_flags", "_i", "_true")

    def __init__(self, n: int) -> None:
        self._flags = [False] * max(1, n)
        self._i = 0
        self._count = 0
        self._true = 0

    def add(self, flag: bool) -> float:
        flags = self._flags
        i = self._i
        self._true += flag - flags[i]
        flags[i] = flag
        i += 1
        n = len(flags)
        if i == n:
            i = 0
        if self._count < n:
            self._count += 1
        self._i = i
        return self._true / self._count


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
    """The windowed information matrix sum psi psi^T, psi = [y, u, 1], and its least eigenvalue.

    Kept in blocks of ``block`` samples: a sample is two appends; each full block
    is summed once into a ring of block sums, and the least eigenvalue of the
    window (the last ``n`` samples rounded up to whole blocks) is updated then.
    The running total is recomputed exactly from the ring each time it wraps.
    """

    __slots__ = ("_block", "_g", "_i", "_ring", "_us", "_ys", "smallest")

    def __init__(self, n: int, block: int = 10) -> None:
        self._block = max(1, block)
        blocks = max(1, -(-n // self._block))
        self._ring: list[tuple[float, ...]] = [(0.0,) * 6] * blocks
        self._i = 0
        self._g = [0.0] * 6  # the ring's total
        self._ys: list[float] = []
        self._us: list[float] = []
        self.smallest = 0.0  # of the whole blocks in the window

    def add(self, y: float, u: float) -> float:
        """Add one regressor; the least eigenvalue as of the last whole block."""
        if not (finite(y) and finite(u)):
            return self.smallest
        ys = self._ys
        ys.append(y)
        self._us.append(u)
        if len(ys) == self._block:
            self._close_block()
        return self.smallest

    def _close_block(self) -> None:
        ys, us = self._ys, self._us
        block = _block_sums(ys, us)
        ring = self._ring
        i = self._i
        old = ring[i]
        ring[i] = block
        i += 1
        if i == len(ring):
            i = 0
            self._g = [math.fsum(column) for column in zip(*ring, strict=True)]
        else:
            self._g = [g + n - o for g, n, o in zip(self._g, block, old, strict=True)]
        self._i = i
        ys.clear()
        us.clear()
        g = self._g
        self.smallest = smallest_eigenvalue_3x3(g) if g[5] > 0.0 else 0.0

    def matrix(self) -> list[float]:
        """[g00 g01 g02 g11 g12 g22] of the whole blocks and the block being filled."""
        partial = _block_sums(self._ys, self._us)
        return [g + p for g, p in zip(self._g, partial, strict=True)]

    def smallest_eigenvalue(self) -> float:
        """Of ``matrix()`` (the partial block included)."""
        g = self.matrix()
        return smallest_eigenvalue_3x3(g) if g[5] > 0.0 else 0.0


def _block_sums(ys: list[float], us: list[float]) -> tuple[float, ...]:
    return (
        sum(map(mul, ys, ys)),
        sum(map(mul, ys, us)),
        sum(ys),
        sum(map(mul, us, us)),
        sum(us),
        float(len(ys)),
    )


class BoundContact:
    """Does the estimator want to leave the box?  More than ``share`` of the last ``n``
    samples were at a face: the estimator's step was projected back into the box, or
    (while a projection lies in the window) an estimate is within ``near`` of a face, in
    the motor's terms (``_near_faces``).  A share, not a run of consecutive samples,
    because an estimator that projects in its own metric (rls) leaves a face by a hair on
    the samples between two projections while the data keep pushing it out, and at a
    constant speed may sit by the face without a push; of the whole window, so that the
    first projections after a start do not count as many.  ``pinned`` is the position
    alone: on a face (within ``tolerance``), no model to trust however well it predicts at
    one operating point."""

    __slots__ = ("_faces", "_i", "_near", "_projected", "_true", "_window", "box", "limit")

    def __init__(
        self,
        box: ParameterBox,
        n: int,
        share: float = 0.5,
        near: float = 1e-3,
        tolerance: float = 1e-9,
    ) -> None:
        self.box = box
        self._window = [0] * max(1, n)  # 0 clear, 1 near a face, 2 projected
        self._i = 0
        self._true = 0  # samples at a face in the window
        self._projected = 0  # of which projected
        self.limit = share * len(self._window)
        self._near = _near_faces(box, near)
        self._faces = (
            box.a_min + tolerance,
            box.a_max - tolerance,
            box.b_min + tolerance,
            box.b_max - tolerance,
            box.d_min + tolerance,
            box.d_max - tolerance,
        )

    def add(self, projected: bool, a: float, b: float, d: float, counts: bool = True) -> bool:
        """One sample: was the estimator's latest step projected, and where are its
        estimates?  True: in contact.  ``counts`` false: the sample counts as clear (the
        data did not excite the estimator: a face it rests on then is no evidence)."""
        if not counts:
            mark = 0
        elif projected:
            mark = 2
        elif self._projected > 0:
            a_lo, a_hi, b_lo, b_hi, d_lo, d_hi = self._near
            mark = 0 if a_lo < a < a_hi and b_lo < b < b_hi and d_lo < d < d_hi else 1
        else:
            mark = 0
        window = self._window
        i = self._i
        old = window[i]
        self._true += (mark > 0) - (old > 0)
        self._projected += (mark == 2) - (old == 2)
        window[i] = mark
        i += 1
        self._i = 0 if i == len(window) else i
        return self._true > self.limit

    @property
    def share(self) -> float:
        """Of the whole window (samples not yet seen count as clear)."""
        return self._true / len(self._window)

    def pinned(self, a: float, b: float, d: float) -> bool:
        a_lo, a_hi, b_lo, b_hi, d_lo, d_hi = self._faces
        return not (a_lo < a < a_hi and b_lo < b < b_hi and d_lo < d < d_hi)


def _near_faces(box: ParameterBox, near: float) -> tuple[float, float, float, float, float, float]:
    """The inner faces of the band ``near`` wide along each face, in the motor's terms:
    relative to B Ts / J = -ln a for a (a face at a = 0.999996 and a motor at 0.9998 are
    40 times apart in friction, though 2e-4 of the box's width), relative to b (> 0), and
    relative to the box's width for d (which crosses zero)."""
    wa, wd = box.a_max - box.a_min, box.d_max - box.d_min
    a_lo = box.a_min ** (1.0 - near) if box.a_min > 0.0 else box.a_min + near * wa
    a_hi = box.a_max ** (1.0 + near) if 0.0 < box.a_max <= 1.0 else box.a_max - near * wa
    return (
        a_lo,
        a_hi,
        box.b_min * (1.0 + near),
        box.b_max * (1.0 - near),
        box.d_min + near * wd,
        box.d_max - near * wd,
    )


class FramePeriod:
    """The feedback frames' mean period over windows of ``window_s``: ``add(t)`` returns the
    mean of a window just completed, else None.  (``sample_time`` must equal the drive's
    message period; a drive sending at another rate shows here within one window.)"""

    __slots__ = ("_count", "_first_s", "_last_s", "window_s")

    def __init__(self, window_s: float = 1.0) -> None:
        self.window_s = window_s
        self._first_s: float | None = None
        self._last_s = 0.0
        self._count = 0

    def add(self, t_s: float) -> float | None:
        first = self._first_s
        if first is None:
            self._first_s = t_s
            self._count = 0
            return None
        self._count += 1
        self._last_s = t_s
        if t_s - first < self.window_s:
            return None
        mean = (t_s - first) / self._count
        self._first_s = t_s
        self._count = 0
        return mean
