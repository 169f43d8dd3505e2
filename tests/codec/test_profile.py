from __future__ import annotations

import math
from pathlib import Path

import cantools
import pytest
from hypothesis import given
from hypothesis import strategies as st

from drivectl.codec import (
    ControllerStatus,
    DrivectlProfile,
    DriveFeedback,
    Reason,
    Setpoint,
    compile_dbc,
)
from drivectl.codec.crc import crc8_sae_j1850
from drivectl.errors import FrameError

ROOT = Path(__file__).resolve().parents[2]
DBC = (ROOT / "config/drivectl.dbc").read_text()
LAYOUTS = compile_dbc(DBC)
CANTOOLS = cantools.database.load_string(DBC)


def pair(node: int = 1) -> tuple[DrivectlProfile, DrivectlProfile]:
    return DrivectlProfile(LAYOUTS, node), DrivectlProfile(LAYOUTS, node)


FB = DriveFeedback(6.01, True, False, False, True, 1, 1)


def test_ids_are_base_plus_node() -> None:
    p = DrivectlProfile(LAYOUTS, 5)
    assert (p.feedback_id, p.command_id, p.status_id, p.setpoint_id) == (0x185, 0x205, 0x285, 0x305)
    with pytest.raises(ValueError):
        DrivectlProfile(LAYOUTS, 0)


def test_feedback_round_trip_and_crc_covers_id_and_bytes_1_to_7() -> None:
    drive, ctl = pair()
    data = drive.encode_feedback(FB)
    assert len(data) == 8
    assert data[0] == crc8_sae_j1850(bytes([0x81, 0x01]) + data[1:])
    assert ctl.decode_feedback(0x181, data) == FB


def test_encoder_quantum_is_exact_on_the_wire() -> None:
    drive, ctl = pair()
    for k in range(-2000, 2000, 7):
        y = 0.01 * k
        fb = ctl.decode_feedback(0x181, drive.encode_feedback(FB._replace(velocity_rad_s=y)))
        assert fb is not None
        assert fb.velocity_rad_s == pytest.approx(y, abs=1e-12)
        assert round(fb.velocity_rad_s * 100) == k


def test_command_round_trip() -> None:
    ctl, drive = pair()
    for torque in (0.0, -1.23456, 4.99999, -5.0):
        cmd = drive.decode_command(0x201, ctl.encode_command(torque, True))
        assert cmd is not None
        assert cmd.torque_nm == pytest.approx(torque, abs=5e-6)
        assert cmd.enable


def test_setpoint_and_status_round_trip() -> None:
    host, ctl = pair()
    sp = ctl.decode_setpoint(0x301, host.encode_setpoint(Setpoint(-3.5, True, False)))
    assert sp == Setpoint(-3.5, True, False)
    status = ControllerStatus(1, 0, 0.88119, 0.48116, 0.0358, True, False, False, False)
    back = ctl.decode_status(ctl.encode_status(status))
    assert back.state == 1 and back.adapting and not back.fallback
    assert (back.a_hat, back.b_hat, back.d_hat) == pytest.approx(
        (0.88119, 0.48116, 0.0358), abs=2e-4
    )


def test_status_clamps_estimates_it_cannot_carry() -> None:
    ctl = DrivectlProfile(LAYOUTS, 1)
    status = ControllerStatus(1, 0, 0.9, 50.0, -9.0, True, False, False, False)
    back = ctl.decode_status(ctl.encode_status(status))
    assert back.b_hat == pytest.approx(13.107) and back.d_hat == pytest.approx(-3.2767)


def test_every_rejection_reason_is_counted() -> None:
    drive, ctl = pair()
    good = [drive.encode_feedback(FB) for _ in range(6)]
    assert ctl.decode_feedback(0x181, good[0]) is not None
    assert ctl.decode_feedback(0x182, good[1]) is None  # another node's id
    assert ctl.decode_feedback(0x181, good[1][:7]) is None  # DLC 7
    bad_crc = bytes([good[1][0] ^ 0x01]) + good[1][1:]
    assert ctl.decode_feedback(0x181, bad_crc) is None
    assert ctl.decode_feedback(0x181, good[1]) is not None
    assert ctl.decode_feedback(0x181, good[1]) is None  # repeat
    assert ctl.decode_feedback(0x181, good[5]) is not None  # counter 1 -> 5: a jump, not invalid
    # NaN marker and out of range, sealed with valid CRC and counter by a raw sender
    layout = LAYOUTS["DriveFeedback"]
    i = layout.index("Velocity")
    sender = DrivectlProfile(LAYOUTS, 1)._fb_tx
    sender.counter = 6
    values = [0.0] * len(layout.signals)
    raw = bytearray(sender.seal(values))
    raw[2:6] = (-(2**31)).to_bytes(4, "little", signed=True)
    raw[0] = crc8_sae_j1850(bytes([0x81, 0x01]) + bytes(raw[1:]))
    assert ctl.decode_feedback(0x181, bytes(raw)) is None
    raw[1] = (raw[1] & 0xF0) | 7
    raw[2:6] = (2_100_000_000).to_bytes(4, "little", signed=True)  # 21000 rad/s > 20000
    raw[0] = crc8_sae_j1850(bytes([0x81, 0x01]) + bytes(raw[1:]))
    assert ctl.decode_feedback(0x181, bytes(raw)) is None
    assert i == 6
    assert ctl.rejected() == {
        f"DriveFeedback.{r}": 1
        for r in (
            Reason.WRONG_ID,
            Reason.WRONG_DLC,
            Reason.BAD_CRC,
            Reason.COUNTER_REPEAT,
            Reason.NON_FINITE,
            Reason.OUT_OF_RANGE,
        )
    }


def test_one_lost_frame_is_accepted_and_counted() -> None:
    drive, ctl = pair()
    frames = [drive.encode_feedback(FB) for _ in range(4)]
    assert ctl.decode_feedback(0x181, frames[0]) is not None
    assert ctl.decode_feedback(0x181, frames[2]) is not None  # frame 1 lost: delta 2
    assert ctl.feedback_lost == 1
    assert ctl.rejected_total() == 0


def test_a_jump_is_lost_frames_not_an_invalid_frame() -> None:
    drive, ctl = pair()
    frames = [drive.encode_feedback(FB) for _ in range(10)]
    assert ctl.decode_feedback(0x181, frames[0]) is not None
    assert ctl.decode_feedback(0x181, frames[6]) is not None  # counter 0 -> 6: five lost
    assert ctl.feedback_stream.jumps == 1
    assert ctl.feedback_lost == 5  # at least: the counter cannot tell 5 from 21
    assert ctl.rejected_total() == 0
    assert ctl.decode_feedback(0x181, frames[7]) is not None  # resynchronized on 6
    assert ctl.decode_feedback(0x181, frames[7]) is None  # and a repeat is still refused
    assert ctl.rejected_total() == 1


def test_counter_wraps_modulo_16() -> None:
    drive, ctl = pair()
    for _ in range(40):
        assert ctl.decode_feedback(0x181, drive.encode_feedback(FB)) is not None


@pytest.mark.parametrize("torque", [math.nan, math.inf, -math.inf, 1000.5, -2000.0])
def test_nothing_outside_the_limits_is_encoded(torque: float) -> None:
    ctl = DrivectlProfile(LAYOUTS, 1)
    with pytest.raises(FrameError, match='Expected signal "Torque" value in'):
        ctl.encode_command(torque, True)


@given(data=st.binary(min_size=0, max_size=9), can_id=st.sampled_from([0x181, 0x182, 0x201, 0x7FF]))
def test_random_payloads_never_raise(data: bytes, can_id: int) -> None:
    ctl = DrivectlProfile(LAYOUTS, 1)
    for _ in range(2):
        fb = ctl.decode_feedback(can_id, data)
        if fb is not None:
            assert math.isfinite(fb.velocity_rad_s)
            assert -20000 <= fb.velocity_rad_s <= 20000
        ctl.decode_setpoint(can_id, data)
        ctl.decode_command(can_id, data)


@given(data=st.binary(min_size=8, max_size=8))
def test_compiled_unpack_agrees_with_cantools(data: bytes) -> None:
    for name, layout in LAYOUTS.items():
        ours = layout.unpack(data)
        theirs = CANTOOLS.get_message_by_name(name).decode(data, scaling=True, decode_choices=False)
        if isinstance(ours, str):
            continue  # rejected (not available / out of range): cantools does not check
        for sig, value in zip(layout.signals, ours, strict=True):
            assert value == pytest.approx(theirs[sig.name], rel=1e-12, abs=1e-12), sig.name


@given(
    velocity=st.floats(-20000, 20000),
    flags=st.lists(st.booleans(), min_size=4, max_size=4),
    delay=st.integers(0, 15),
    latch=st.integers(0, 3),
)
def test_compiled_pack_agrees_with_cantools(
    velocity: float, flags: list[bool], delay: int, latch: int
) -> None:
    drive = DrivectlProfile(LAYOUTS, 1)
    fb = DriveFeedback(velocity, *flags, delay, latch)
    data = drive.encode_feedback(fb)
    theirs = CANTOOLS.get_message_by_name("DriveFeedback").decode(data, decode_choices=False)
    assert theirs["Velocity"] == pytest.approx(velocity, abs=5.1e-6)
    assert theirs["InputDelaySamples"] == delay and theirs["LatchMode"] == latch
    assert [theirs[n] for n in ("Enabled", "DriveFault", "WatchdogTripped", "TorqueLimited")] == [
        int(f) for f in flags
    ]
