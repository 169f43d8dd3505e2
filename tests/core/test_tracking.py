"""The model-independent monitors (``core/tracking.py``): a tracking error beyond what the
noise and the reference's motion allow, a runaway at once, a kick already recovered from
left alone, a saturated command the speed does not answer."""

from __future__ import annotations

from drivectl.core.tracking import NO_RESPONSE, TRACKING, TrackingMonitor

TS = 0.02
WINDOW = 25  # 0.5 s


def monitor() -> TrackingMonitor:
    return TrackingMonitor(WINDOW, WINDOW, 0.015, TS, 5.0, sigmas=30.0, motion_share=0.1)


def feed(m: TrackingMonitor, errors: list[float], reference: float = 4.0, u: float = 1.0) -> int:
    """Each error as y - y_m with the reference model at the reference (quiet); the flags
    of the last sample, or of the first that raised any."""
    flags = 0
    for e in errors:
        flags = m.add(reference + e, reference, reference, u)
        if flags:
            return flags
    return flags


def test_the_quiet_level_is_learnt_and_a_steady_error_beyond_it_trips() -> None:
    m = monitor()
    noise = [0.004 * ((k * 7919) % 11 - 5) / 5 for k in range(2000)]  # +-0.004, 40 s
    assert feed(m, noise) == 0
    assert m.quiet_rad_s < 0.01  # learnt down from the prior 0.015
    assert feed(m, [0.02] * WINDOW) == 0  # 5 quiet levels: no
    assert feed(m, [0.5] * (WINDOW + 1)) == TRACKING  # far beyond: after the window


def test_a_kick_already_recovered_from_is_left_alone() -> None:
    m = monitor()
    kick = [1.0 * 0.5**k for k in range(WINDOW * 2)]  # 1 rad/s, halved each sample
    assert feed(m, [0.0] * 50 + kick) == 0
    lasting = [1.0] * 5 + [0.0] * WINDOW  # the same size held for 0.1 s: still there
    assert feed(monitor(), [0.0] * 50 + lasting) == TRACKING


def test_a_runaway_trips_before_the_window_fills() -> None:
    m = monitor()
    feed(m, [0.0] * 100)
    growing = [0.2 * 1.3**k for k in range(20)]  # 0.2 rad/s, growing 30 % a sample
    raised_at = next(k for k, e in enumerate(growing) if feed(m, [e]) & TRACKING)
    assert raised_at < WINDOW // 2 and growing[raised_at] < 10.0


def test_the_reference_moving_raises_the_threshold_by_a_share_of_its_motion() -> None:
    m = monitor()
    flags = 0
    for _ in range(WINDOW + 1):  # the model 3 rad/s from the reference, the error 0.2
        flags |= m.add(2.2, 2.0, 5.0, 1.0)
    assert flags == 0 and m.threshold > 0.3


def test_a_saturated_command_the_speed_does_not_answer_is_no_response() -> None:
    m = monitor()
    flags = 0
    for _ in range(WINDOW + 1):  # at the limit, the speed stuck at 0 (a jammed shaft)
        flags |= m.add(0.0, 4.0, 6.0, 5.0)
    assert flags & NO_RESPONSE
    answering = monitor()
    flags = 0
    for k in range(3 * WINDOW):  # at the limit, the speed climbing: it answers
        flags |= answering.add(0.2 * k, 4.0 + 0.2 * k, 30.0, 5.0)
    assert not flags & NO_RESPONSE


def test_infinite_sigmas_turn_both_monitors_off() -> None:
    m = TrackingMonitor(WINDOW, WINDOW, 0.015, TS, 5.0, sigmas=float("inf"))
    flags = 0
    for k in range(3 * WINDOW):  # jammed at the limit, then running away
        flags |= m.add(0.0, 4.0, 6.0, 5.0)
        flags |= m.add(1.3**k, 0.0, 0.0, 1.0)
    assert flags == 0


def test_an_oscillation_from_the_start_trips_before_the_window_fills() -> None:
    # the run's first window: an error that grows (a loop unstable from its start) trips
    # once the half-window's RMS, the samples to come counted as zero, is past the
    # threshold; a start-up kick that decays is left to the full window
    growing = [0.3 * (-1.0) ** (k // 3) * 1.08**k for k in range(WINDOW)]  # (under the runaway)
    m = monitor()
    raised_at = next(k for k, e in enumerate(growing) if feed(m, [e]) & TRACKING)
    assert WINDOW // 2 <= raised_at < WINDOW - 1
    decaying = [2.0 * 0.9**k for k in range(WINDOW)]
    assert feed(monitor(), decaying) == 0
