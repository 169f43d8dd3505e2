"""drivectl's own protocol behind the seam: frames -> typed events, intents -> frames."""

from __future__ import annotations

from pathlib import Path

from drivectl.codec import DrivectlProfile, DriveFeedback, compile_dbc
from drivectl.protocols.base import DriveState, DriveStatus, DriveTiming, Feedback, Rejected
from drivectl.protocols.drivectl import DrivectlProtocol

ROOT = Path(__file__).resolve().parents[2]
LAYOUTS = compile_dbc((ROOT / "config/drivectl.dbc").read_text())


def pair() -> tuple[DrivectlProtocol, DrivectlProfile]:
    return DrivectlProtocol(DrivectlProfile(LAYOUTS, 1)), DrivectlProfile(LAYOUTS, 1)


def feedback(drive: DrivectlProfile, y: float = 0.5, **bits: bool) -> bytes:
    return drive.encode_feedback(
        DriveFeedback(
            y,
            bits.get("enabled", True),
            bits.get("fault", False),
            bits.get("watchdog", False),
            False,
            1,
            1,  # next_sample
        )
    )


def test_the_first_frame_announces_timing_and_state_then_only_samples() -> None:
    p, drive = pair()
    assert p.receive_ids == (0x181,) and p.send_ids == (0x201,)
    assert p.on_frame(0x181, feedback(drive), 0.0) == (
        DriveTiming(1, "next_sample"),
        DriveState(DriveStatus.ENABLED, 0, "enabled"),
        Feedback(0.5, 0.0, 0),
    )
    assert p.on_frame(0x181, feedback(drive, 0.6), 0.02) == (Feedback(0.6, 0.02, 0),)


def test_a_state_change_comes_before_its_sample() -> None:
    p, drive = pair()
    p.on_frame(0x181, feedback(drive), 0.0)
    state, sample = p.on_frame(0x181, feedback(drive, enabled=False, watchdog=True), 0.02)
    assert state == DriveState(DriveStatus.FAULTED, 2, "the drive's command watchdog expired")
    assert sample == Feedback(0.5, 0.02, 0)
    (state, _) = p.on_frame(0x181, feedback(drive, enabled=False), 0.04)
    assert state.status is DriveStatus.READY


def test_counter_gaps_are_lost_samples_and_bad_frames_rejections() -> None:
    p, drive = pair()
    p.on_frame(0x181, feedback(drive), 0.0)
    feedback(drive)  # lost on the way
    assert p.on_frame(0x181, feedback(drive), 0.04) == (Feedback(0.5, 0.04, 1),)
    assert p.on_frame(0x181, b"\x00" * 8, 0.06) == (Rejected("DriveFeedback", "bad_crc", 1),)
    assert p.on_frame(0x182, feedback(drive), 0.06) == ()  # another node's: not ours
    assert p.rejected() == {"DriveFeedback.bad_crc": 1}


def test_the_enable_bit_follows_the_intents() -> None:
    p, drive = pair()

    def sent(frames: tuple[tuple[int, bytes], ...] | list[tuple[int, bytes]]) -> list:  # type: ignore[type-arg]
        return [drive.decode_command(i, d) for i, d in frames]

    (cmd,) = sent(p.enable(0.0))
    assert (cmd.torque_nm, cmd.enable) == (0.0, True)
    (cmd,) = sent([p.torque(1.5)])
    assert (cmd.torque_nm, cmd.enable) == (1.5, True)
    for intent in (p.disable, p.clear_faults, p.estop):
        (cmd,) = sent(intent(0.0))
        assert (cmd.torque_nm, cmd.enable) == (0.0, False)
        (cmd,) = sent([p.torque(1.5)])
        assert not cmd.enable  # the drive ignores torque until enabled again
    assert p.poll(1.0) == ((), ())  # no heartbeat of its own


def test_enable_sends_nothing_to_a_drive_that_reports_enabled() -> None:
    p, drive = pair()
    p.on_frame(0x181, feedback(drive, enabled=True), 0.0)
    assert p.enable(0.0) == ()
    cmd = drive.decode_command(*p.torque(1.0))
    assert cmd is not None and cmd.enable
