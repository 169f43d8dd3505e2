"""The population's distributions and their Gaussian copula (drivectl/sweep/population.py)."""

from __future__ import annotations

import math

import numpy as np

from drivectl.sweep.population import (
    Choice,
    Normal,
    Uniform,
    correlation_matrix,
    draw,
    is_positive_definite,
)
from drivectl.sweep.summary import spearman


def test_each_distribution_draws_within_its_range_and_in_its_shares() -> None:
    dists = (Uniform(0.8, 1.2), Normal(1.0, 0.2, 0.9, 1.1), Choice((0, 1, 2)))
    rows = draw(dists, np.eye(3), 30_000, np.random.default_rng(1))
    uniform, normal, choice = (np.array([r[i] for r in rows]) for i in range(3))
    assert uniform.min() >= 0.8 and uniform.max() <= 1.2
    assert abs(uniform.mean() - 1.0) < 0.005
    assert normal.min() == 0.9 and normal.max() == 1.1  # the clipped mass lands on the ends
    # P(|z| > 0.5) of N(1, 0.2) at the clip: 0.617 of the draws sit on an end
    assert abs(np.mean((normal == 0.9) | (normal == 1.1)) - 0.617) < 0.01
    for value in (0, 1, 2):
        assert abs(np.mean(choice == value) - 1 / 3) < 0.01


def test_a_correlation_goes_into_the_ranks() -> None:
    # a Gaussian copula with rho: Spearman's rank correlation is (6/pi) asin(rho/2)
    c = correlation_matrix(["j", "load", "b"], [("j", "load", 0.6)])
    rows = draw((Uniform(0, 1), Uniform(5, 6), Uniform(0, 1)), c, 20_000, np.random.default_rng(2))
    j, load, b = (np.array([r[i] for r in rows]) for i in range(3))
    assert abs(spearman(j, load) - 6 / math.pi * math.asin(0.3)) < 0.02
    assert abs(spearman(j, b)) < 0.02


def test_the_same_generator_draws_the_same() -> None:
    dists = (Uniform(0, 1), Choice(("a", "b")))
    first = draw(dists, np.eye(2), 50, np.random.default_rng(7))
    assert first == draw(dists, np.eye(2), 50, np.random.default_rng(7))
    assert first != draw(dists, np.eye(2), 50, np.random.default_rng(8))


def test_correlations_no_population_can_have_are_found() -> None:
    names = ["a", "b", "c"]
    bad = correlation_matrix(names, [("a", "b", 0.9), ("b", "c", 0.9), ("a", "c", -0.9)])
    assert not is_positive_definite(bad)
    assert is_positive_definite(correlation_matrix(names, [("a", "b", 0.9)]))
