"""Receive-to-send latency per sample: a preallocated window, summarized off the sample path."""

from __future__ import annotations

from array import array


class LatencyWindow:
    __slots__ = ("_n", "_values", "max_us", "total")

    def __init__(self, capacity: int = 65536) -> None:
        self._values = array("d", bytes(8 * capacity))
        self._n = 0
        self.max_us = 0.0
        self.total = 0

    def add(self, latency_us: float) -> None:
        if self._n < len(self._values):
            self._values[self._n] = latency_us
            self._n += 1
        if latency_us > self.max_us:
            self.max_us = latency_us
        self.total += 1

    def summary(self) -> tuple[int, float, float, float]:
        """(count, p50, p99, max) in microseconds over the window; then starts a new window."""
        values = sorted(self._values[: self._n])
        n = len(values)
        self._n = 0
        peak, self.max_us = self.max_us, 0.0
        if not n:
            return 0, 0.0, 0.0, peak
        return n, values[n // 2], values[min(n - 1, int(0.99 * n))], peak
