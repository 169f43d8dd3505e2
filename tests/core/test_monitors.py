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
from drivectl.core.zoh import ParameterBox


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


def test_bound_contact_pinned_is_a_face_within_the_tolerance() -> None:
    from drivectl.core.monitors import BoundContact
    from drivectl.core.zoh import ParameterBox

    contact = BoundContact(ParameterBox(0.0, 1.0, 0.05, 1.5, -1.5, 1.5), 10, tolerance=1e-6)
    assert not contact.pinned(0.5, 0.4, 0.0)
    assert contact.pinned(1.0, 0.4, 0.0) and contact.pinned(0.5, 0.05 + 5e-7, 0.0)
    assert contact.pinned(0.5, 0.4, -1.5) and not contact.pinned(0.5, 0.4, -1.5 + 2e-6)


BOX = ParameterBox(0.5, 0.999, 0.05, 1.5, -1.5, 1.5)


def test_bound_contact_trips_past_half_of_the_whole_window() -> None:
    from drivectl.core.monitors import BoundContact

    contact = BoundContact(BOX, 10)
    inside = (0.9, 0.4, 0.0)
    # projected from the start: the samples not yet seen count as clear
    assert [contact.add(True, *inside) for _ in range(6)] == [False] * 5 + [True]
    # alternating (rls leaving a face by a hair between two projections): in contact
    contact = BoundContact(BOX, 10)
    flags = [contact.add(k % 2 == 0, BOX.a_max - 1e-7, 0.4, 0.0) for k in range(20)]
    assert flags[-1] and contact.share == 1.0  # the samples between count as at the face
    # far inside between the projections: half of the window, not more
    contact = BoundContact(BOX, 10)
    flags = [contact.add(k % 2 == 0, *inside) for k in range(20)]
    assert not any(flags) and contact.share == 0.5


def test_bound_contact_counts_the_face_only_while_a_projection_is_in_the_window() -> None:
    from drivectl.core.monitors import BoundContact

    contact = BoundContact(BOX, 10)
    by_the_face = (0.9, BOX.b_min * 1.0005, 0.0)  # 0.05 % of b from its face
    assert not any(contact.add(False, *by_the_face) for _ in range(30))  # a motor near b_min
    assert contact.share == 0.0
    contact.add(True, *by_the_face)
    assert [contact.add(False, *by_the_face) for _ in range(5)][-1]  # 6 of 10
    flags = [contact.add(False, *by_the_face) for _ in range(20)]
    assert not flags[-1] and contact.share == 0.0  # the projection has left the window


def test_bound_contact_near_a_is_in_terms_of_friction() -> None:
    from drivectl.core.monitors import BoundContact

    wide = ParameterBox(4.5e-5, 0.999996, 0.001, 20.0, -10.0, 10.0)  # a WIDE box at 10 ms
    contact = BoundContact(wide, 4)
    contact.add(True, 0.5, 1.0, 0.0)
    # the near-integrator's a = 0.99983 is 2e-4 of the box's width from a_max, but its
    # friction B Ts / J = 1.7e-4 is 40 times the face's 4e-6: not near
    assert not [contact.add(False, 0.99983, 1.0, 0.0) for _ in range(3)][-1]
    contact = BoundContact(wide, 4)
    contact.add(True, 0.5, 1.0, 0.0)
    assert [contact.add(False, 0.999996 - 1e-9, 1.0, 0.0) for _ in range(3)][-1]


def test_frame_period_is_the_mean_over_each_window() -> None:
    from drivectl.core.monitors import FramePeriod

    p = FramePeriod(1.0)
    means = [p.add(0.01 * k) for k in range(251)]
    done = [m for m in means if m is not None]
    assert done == [pytest.approx(0.01), pytest.approx(0.01)]  # at 1.0 s and 2.0 s
