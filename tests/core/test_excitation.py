"""Identification's experiment, pure: the PRBS on the offset's PI, the guard, the record."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drivectl.core.excitation import Excitation, ExcitationSettings
from drivectl.core.fallback import PiGains
from drivectl.core.supervisor import State

SETTINGS = ExcitationSettings(
    speed_offset_rad_s=10.0,
    amplitude=1.0,
    hold_samples=5,
    settle_samples=20,
    excite_samples=100,
    guard_rad_s=8.0,
    torque_limit=5.0,
    gains=PiGains(0.0, 0.0),  # no PI: the command is the PRBS alone
    sample_time_s=0.02,
    seed=3,
)


def test_the_offset_alone_while_settling_then_plus_minus_amplitude_held() -> None:
    exc = Excitation(SETTINGS)
    assert [exc.command(k, 10.0) for k in range(20)] == [0.0] * 20
    levels = [exc.command(k, 10.0) for k in range(20, 120)]
    assert set(levels) == {-1.0, 1.0}
    runs = np.diff(np.flatnonzero(np.diff(levels)))  # the lengths between switches
    assert all(r % 5 == 0 for r in runs)
    assert exc.command(120, 10.0) == 0.0  # past the excitation: the offset's PI alone
    again = Excitation(SETTINGS)
    assert [again.command(k, 10.0) for k in range(120)] == [0.0] * 20 + levels  # seeded


def test_the_guard_points_the_level_back_towards_the_offset() -> None:
    exc = Excitation(SETTINGS)
    high = [exc.command(k, 18.5) for k in range(20, 120)]  # 8.5 above: never more torque
    assert set(high) == {-1.0}
    low = [Excitation(SETTINGS).command(k, 1.5) for k in range(20, 120)]
    assert max(low) <= 1.0 and exc.guarded > 0


def test_the_offset_pi_adds_and_the_sum_is_clipped_at_the_torque_limit() -> None:
    pi = Excitation(ExcitationSettings(**{**_fields(), "gains": PiGains(10.0, 0.0)}))
    assert pi.command(0, 9.5) == pytest.approx(5.0)  # kp 10 x 0.5 rad/s
    assert pi.command(30, 0.0) == 5.0  # clipped (100 + 1)
    assert pi.command(30, 20.0) == -5.0


def test_only_running_samples_of_the_window_are_recorded_and_a_gap_blanks_the_next() -> None:
    exc = Excitation(SETTINGS)
    for k in range(120):
        lost = 1 if k == 50 else 0
        # the drive enabled late (INIT), then FALLBACK for a while: it runs there too
        state = State.INIT if k < 22 else State.FALLBACK if 60 <= k < 70 else State.ADAPTIVE
        exc.sent(k, 10.0 + k, float(k), state, lost)
    assert exc.finished and exc.stopped_in is None  # (its end: the controller's ramp)
    assert math.isnan(exc.torque[1])  # k 21, INIT: no torque of the experiment went out
    assert exc.torque[2] == 22.0 and exc.velocity[2] == 32.0 and exc.torque[45] == 65.0
    blanked = np.flatnonzero(np.isnan(exc.velocity))
    assert list(blanked) == [0, 1, 30, 31, 32, 33]  # k 50 and the three delays after it
    assert exc.lost == 1 and exc.taken == 98 and not exc.complete


def test_a_stop_by_the_supervisor_ends_it_and_says_where() -> None:
    exc = Excitation(SETTINGS)
    for k in range(40):
        exc.sent(k, 10.0, 0.5, State.ADAPTIVE, 0)
    assert not exc.finished
    exc.sent(40, 10.0, 0.0, State.SAFE_STOP, 0)
    assert exc.finished and exc.stopped_in is State.SAFE_STOP
    exc.sent(41, 10.0, 0.0, State.ADAPTIVE, 0)  # (never again, whatever comes)
    assert exc.taken == 20


def test_bad_settings_are_refused() -> None:
    with pytest.raises(ValueError, match="amplitude"):
        ExcitationSettings(**{**_fields(), "amplitude": 6.0})
    with pytest.raises(ValueError, match="hold >= 1"):
        ExcitationSettings(**{**_fields(), "hold_samples": 0})


def _fields() -> dict[str, object]:
    return {f: getattr(SETTINGS, f) for f in SETTINGS.__dataclass_fields__}


def test_two_directions_reverse_the_offset_after_half_and_record_neither_settling() -> None:
    """The second half at minus the offset, after twice the settling (not recorded), and
    the first samples after the reversal blanked like a gap."""
    both = ExcitationSettings(**{**_fields(), "directions": 2})
    assert (both.first_half, both.reversal_samples, both.samples) == (50, 40, 160)
    exc = Excitation(both)
    assert [exc.offset(k) for k in (0, 69, 70, 109, 110, 159)] == [10, 10, -10, -10, -10, -10]
    # the PRBS's level stays off while the speed crosses zero, and comes back after it
    assert [exc.command(k, -10.0) for k in range(70, 110)] == [0.0] * 40
    assert set(exc.command(k, -10.0) for k in range(110, 160)) == {-1.0, 1.0}
    for k in range(160):
        exc.sent(k, 10.0 if k < 70 else -10.0, float(k), State.ADAPTIVE, 0)
    assert exc.complete and exc.finished
    assert exc.torque[49] == 69.0 and exc.torque[50] == 110.0  # (the settling left out)
    assert list(np.flatnonzero(np.isnan(exc.velocity))) == [50, 51, 52, 53]
    assert np.all(exc.velocity[54:] == -10.0)
    with pytest.raises(ValueError, match="directions"):
        ExcitationSettings(**{**_fields(), "directions": 3})
