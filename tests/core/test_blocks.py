"""The block-means estimator: exact on a noise-free motor, the box mapping, gaps, the seam."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from drivectl.core.blocks import BlockMeans, block_box, from_block, geometric_sum, to_block
from drivectl.core.rls import RecursiveLeastSquares, default_covariance
from drivectl.core.zoh import DiscretePlant, ParameterBox, discretize

BOX = ParameterBox(0.5, 0.9999, 0.001, 0.5, -0.05, 0.05)
TRUE = discretize(0.02, 0.08, 0.5, 0.04, 0.001)  # the lesson's motor at 1 ms


class Recorder:
    """An inner estimator that keeps the regressions it is fed (and never moves)."""

    def __init__(self, theta: DiscretePlant) -> None:
        self._theta = theta
        self.frozen = False
        self.projected = False
        self.calls: list[tuple[float, float, float]] = []

    @property
    def theta(self) -> DiscretePlant:
        return self._theta

    def update(self, y: float, u: float, y_next: float) -> tuple[float, bool]:
        self.calls.append((y, u, y_next))
        return 0.0, True

    def reset(self, theta: DiscretePlant) -> None:
        self._theta = theta

    def copy(self) -> Recorder:
        return Recorder(self._theta)


def drive(est: BlockMeans, n: int, seed: int = 1, y0: float = 0.3) -> list[float]:
    """Feed n regressions of the true motor under a random input; the speeds."""
    rng = np.random.default_rng(seed)
    y, ys = y0, [y0]
    for _ in range(n):
        u = float(rng.normal())
        y_next = TRUE.a * y + TRUE.b * u + TRUE.d
        est.update(y, u, y_next)
        y = y_next
        ys.append(y)
    return ys


def test_the_block_model_predicts_block_means_exactly() -> None:
    m = 5
    inner = Recorder(to_block(TRUE, m))
    est = BlockMeans(inner, m, BOX)
    ys = drive(est, 6 * m)
    assert len(inner.calls) == 5  # one per block after the first
    big = to_block(TRUE, m)
    for n, (y0, u, y1) in enumerate(inner.calls):
        assert y0 == sum(ys[n * m : (n + 1) * m]) / m
        assert y1 == sum(ys[(n + 1) * m : (n + 2) * m]) / m
        assert abs(y1 - (big.a * y0 + big.b * u + big.d)) < 1e-12


def test_adapts_once_a_block_and_returns_the_one_step_error() -> None:
    m = 4
    est = BlockMeans(Recorder(to_block(TRUE, m)), m, BOX)
    y, u = 1.0, 0.5
    y_next = TRUE.a * y + TRUE.b * u + TRUE.d
    adapted = []
    for _ in range(2 * m - 1):  # the first regression brings two speeds
        eps, did = est.update(y, u, y_next + 0.01)
        assert abs(eps - 0.01) < 1e-12  # against (a, b, d) at Ts
        adapted.append(did)
        y = y_next + 0.01
        y_next = TRUE.a * y + TRUE.b * u + TRUE.d
    assert adapted == [False] * (2 * m - 2) + [True]


def test_rls_on_block_means_finds_the_motor_at_ts() -> None:
    m = 6
    box = block_box(BOX, m)
    start = box.project(*to_block(DiscretePlant(0.99, 0.05, 0.0), m))
    inner = RecursiveLeastSquares(1.0, 0.01, box, start, default_covariance(box))
    est = BlockMeans(inner, m, BOX)
    drive(est, 3000)
    for got, want in zip(est.theta, TRUE, strict=True):
        assert abs(got - want) < 1e-6 * max(1.0, abs(want))


def test_a_gap_starts_the_blocks_anew() -> None:
    m = 3
    inner = Recorder(to_block(TRUE, m))
    est = BlockMeans(inner, m, BOX)
    drive(est, 2 * m - 2)
    est.update(5.0, 0.0, 5.0)  # does not continue the last regression: a lost sample
    assert inner.calls == []
    ys = drive(est, 2 * m - 1, y0=7.0)  # (its first y, 7.0, does not continue 5.0 either)
    assert len(inner.calls) == 1  # two whole blocks of the new data, none of the old
    assert inner.calls[0][0] == sum(ys[:m]) / m
    assert est.update(math.nan, 0.0, 1.0)[1] is False


def test_frozen_copy_and_reset_reach_the_inner_estimator() -> None:
    m = 2
    inner = Recorder(to_block(TRUE, m))
    est = BlockMeans(inner, m, BOX)
    est.frozen = True
    assert inner.frozen
    twin = est.copy()
    assert twin.inner is not inner and twin.theta == est.theta
    est.reset(DiscretePlant(0.9, 0.1, 0.01))
    assert inner.theta == to_block(DiscretePlant(0.9, 0.1, 0.01), m)
    assert abs(est.a - 0.9) < 1e-12 and abs(est.b - 0.1) < 1e-12


@given(
    st.floats(0.0, 0.99999),
    st.floats(1e-4, 5.0),
    st.floats(-1.0, 1.0),
    st.integers(2, 20),
)
def test_block_parameters_map_back(a: float, b: float, d: float, m: int) -> None:
    back = from_block(to_block(DiscretePlant(a, b, d), m), m)
    assert abs(back.a - a) < 1e-9
    assert abs(back.b - b) < 1e-9 * max(1.0, b)
    assert abs(back.d - d) < 1e-9


@given(st.floats(0.0, 1.0), st.floats(0.0, 1.0), st.floats(0.0, 1.0), st.integers(2, 20))
def test_the_block_box_holds_every_model_of_the_box(x: float, y: float, z: float, m: int) -> None:
    theta = DiscretePlant(
        BOX.a_min + x * (BOX.a_max - BOX.a_min),
        BOX.b_min + y * (BOX.b_max - BOX.b_min),
        BOX.d_min + z * (BOX.d_max - BOX.d_min),
    )
    assert block_box(BOX, m).contains(*to_block(theta, m), tol=1e-12)


def test_geometric_sum_is_continuous_at_one() -> None:
    assert geometric_sum(1.0, 7) == 7.0
    assert abs(geometric_sum(1.0 - 1e-10, 7) - 7.0) < 1e-8
    assert abs(geometric_sum(0.5, 3) - 1.75) < 1e-15
