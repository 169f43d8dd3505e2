from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from drivectl.core.monitors import (
    EventRate,
    Excitation,
    WindowedRms,
    WindowedShare,
    smallest_eigenvalue_3x3,
)


def test_windowed_rms_forgets_old_values() -> None:
    w = WindowedRms(4)
    for x in (10.0, 10.0, 1.0, 1.0, 1.0, 1.0):
        w.add(x)
    assert w.rms == pytest.approx(1.0)
    w.add(math.nan)  # ignored
    assert w.rms == pytest.approx(1.0) and w.full


def test_windowed_share() -> None:
    w = WindowedShare(4)
    shares = [w.add(f) for f in (True, True, False, False, False)]
    assert shares[-1] == pytest.approx(0.25)


def test_event_rate_slides() -> None:
    r = EventRate(1.0)
    assert r.add(0.0, 3) == 3
    assert r.add(0.5) == 4
    assert r.count(1.2) == 1


@given(st.lists(st.floats(-50, 50), min_size=6, max_size=6))
def test_closed_form_smallest_eigenvalue_matches_numpy(values: list[float]) -> None:
    m = np.array(values).reshape(2, 3)
    a = m.T @ m + np.diag([1e-3, 2e-3, 3e-3])  # symmetric positive semidefinite
    g = [a[0, 0], a[0, 1], a[0, 2], a[1, 1], a[1, 2], a[2, 2]]
    expected = np.linalg.eigvalsh(a)[0]
    assert smallest_eigenvalue_3x3(g) == pytest.approx(expected, abs=1e-6 * (1 + abs(a).max()))


def test_excitation_is_zero_for_a_constant_regressor_and_positive_for_a_rich_one() -> None:
    flat = Excitation(50)
    rich = Excitation(50)
    for k in range(200):
        flat.add(5.0, 1.0)
        rich.add(5.0 + 2 * math.sin(0.3 * k), 1.0 + math.sin(0.77 * k + 1))
    trace = 50 * (25.0 + 1.0 + 1.0)
    assert abs(flat.smallest_eigenvalue()) < 1e-8 * trace  # rank 1: zero to rounding
    assert rich.smallest_eigenvalue() > 1.0


@given(st.lists(st.floats(-1e3, 1e3), min_size=1, max_size=60), st.integers(1, 12))
def test_windowed_rms_is_the_rms_of_the_last_n(values: list[float], n: int) -> None:
    w = WindowedRms(n)
    for x in values:
        rms = w.add(x)
    last = np.array(values[-n:])
    # a running sum: exact to rounding of the largest square since the ring last wrapped
    scale = max(x * x for x in values)
    assert rms**2 == pytest.approx(np.mean(last**2), rel=1e-9, abs=1e-12 * scale)
    assert w.full == (len(values) >= n)


@given(st.lists(st.booleans(), min_size=1, max_size=60), st.integers(1, 12))
def test_windowed_share_is_the_share_of_the_last_n(flags: list[bool], n: int) -> None:
    w = WindowedShare(n)
    for f in flags:
        share = w.add(f)
    assert share == pytest.approx(sum(flags[-n:]) / len(flags[-n:]))


@given(
    st.lists(st.tuples(st.floats(-100, 100), st.floats(-10, 10)), min_size=1, max_size=120),
    st.integers(1, 40),
    st.integers(1, 7),
)
def test_excitation_matrix_covers_the_last_whole_blocks_and_the_partial_one(
    psi: list[tuple[float, float]], n: int, block: int
) -> None:
    e = Excitation(n, block)
    for y, u in psi:
        e.add(y, u)
    blocks = -(-n // block)
    partial = len(psi) % block
    window = psi[max(0, len(psi) - partial - blocks * block) :]
    m = np.array([[y, u, 1.0] for y, u in window])
    g = m.T @ m
    expected = [g[0, 0], g[0, 1], g[0, 2], g[1, 1], g[1, 2], g[2, 2]]
    assert e.matrix() == pytest.approx(expected, rel=1e-9, abs=1e-6)


def test_bound_contact_is_a_face_within_the_tolerance() -> None:
    from drivectl.core.monitors import BoundContact
    from drivectl.core.zoh import ParameterBox

    contact = BoundContact(ParameterBox(0.0, 1.0, 0.05, 1.5, -1.5, 1.5), tolerance=1e-6)
    assert not contact.pinned(0.5, 0.4, 0.0)
    assert contact.pinned(1.0, 0.4, 0.0) and contact.pinned(0.5, 0.05 + 5e-7, 0.0)
    assert contact.pinned(0.5, 0.4, -1.5) and not contact.pinned(0.5, 0.4, -1.5 + 2e-6)
