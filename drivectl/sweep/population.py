"""The motor population: a distribution per parameter, optionally correlated.

Draws go through a Gaussian copula: correlated standard normals z (Cholesky factor of
the correlation matrix), u = Phi(z), each parameter's value its distribution's quantile
at u.  With no correlations the matrix is the identity and the draws are independent.
Pure: the generator is passed in.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from statistics import NormalDist
from typing import Any

import numpy as np

_PHI = NormalDist()


@dataclass(frozen=True)
class Uniform:
    low: float
    high: float

    def quantile(self, z: float) -> float:
        return self.low + (self.high - self.low) * _PHI.cdf(z)


@dataclass(frozen=True)
class Normal:
    """Clipped to [clip_low, clip_high] when those are given (the mass outside lands on them)."""

    mean: float
    std: float
    clip_low: float = -math.inf
    clip_high: float = math.inf

    def quantile(self, z: float) -> float:
        return min(max(self.mean + self.std * z, self.clip_low), self.clip_high)


@dataclass(frozen=True)
class Choice:
    """Each value with the same probability."""

    values: tuple[Any, ...]

    def quantile(self, z: float) -> Any:
        n = len(self.values)
        return self.values[min(int(_PHI.cdf(z) * n), n - 1)]


Distribution = Uniform | Normal | Choice


def correlation_matrix(names: Sequence[str], pairs: Sequence[tuple[str, str, float]]) -> np.ndarray:
    """The identity with each pair's rho at its two places (names by position)."""
    index = {name: i for i, name in enumerate(names)}
    c = np.eye(len(names))
    for first, second, rho in pairs:
        i, j = index[first], index[second]
        c[i, j] = c[j, i] = rho
    return c


def is_positive_definite(c: np.ndarray) -> bool:
    try:
        np.linalg.cholesky(c)
    except np.linalg.LinAlgError:
        return False
    return True


def draw(
    distributions: Sequence[Distribution],
    correlation: np.ndarray,
    count: int,
    rng: np.random.Generator,
) -> list[tuple[Any, ...]]:
    """``count`` draws, each a value per distribution (in their order)."""
    m = len(distributions)
    if m == 0:
        return [() for _ in range(count)]
    z = rng.standard_normal((count, m)) @ np.linalg.cholesky(correlation).T
    return [
        tuple(dist.quantile(float(z[k, i])) for i, dist in enumerate(distributions))
        for k in range(count)
    ]
