from __future__ import annotations

from pathlib import Path
from typing import Any

import can
import pytest

from drivectl.transport import (
    BusState,
    CanLog,
    Transport,
    bus_state_from_error_frame,
    read_can_log,
    unique_virtual_channel,
)


def test_error_frames_give_the_bus_state() -> None:
    assert bus_state_from_error_frame(0x040, bytes(8)) is BusState.BUS_OFF
    assert (
        bus_state_from_error_frame(0x004, bytes([0, 0x10, 0, 0, 0, 0, 0, 0]))
        is BusState.ERROR_PASSIVE
    )
    assert (
        bus_state_from_error_frame(0x004, bytes([0, 0x20, 0, 0, 0, 0, 0, 0]))
        is BusState.ERROR_PASSIVE
    )
    assert bus_state_from_error_frame(0x004, bytes([0, 0x40, 0, 0, 0, 0, 0, 0])) is BusState.ACTIVE
    assert bus_state_from_error_frame(0x100, bytes(8)) is BusState.ACTIVE
    assert (
        bus_state_from_error_frame(0x004, bytes([0, 0x04, 0, 0, 0, 0, 0, 0])) is None
    )  # warning only
    assert bus_state_from_error_frame(0x008, bytes(8)) is None  # protocol violation


def test_virtual_bus_filters_and_delivers() -> None:
    channel = unique_virtual_channel()
    with Transport.virtual(channel, [0x181]) as rx, Transport.virtual(channel, [0x201]) as tx:
        assert tx.send(0x181, b"\x01\x02")
        assert tx.send(0x300, b"\x03")  # not for rx
        frame = rx.recv(0.1)
        assert frame is not None and (frame.can_id, frame.data) == (0x181, b"\x01\x02")
        assert rx.recv(0.0) is None
        assert tx.sent == 2


def test_error_frames_update_the_state_of_the_transport() -> None:
    channel = unique_virtual_channel()
    with Transport.virtual(channel, [0x181]) as rx:
        other = can.Bus(interface="virtual", channel=channel)
        try:
            other.send(
                can.Message(
                    arbitration_id=0x040, is_error_frame=True, data=bytes(8), is_extended_id=False
                )
            )
            frame = rx.recv(0.1)
        finally:
            other.shutdown()
        assert frame is not None and frame.is_error
        assert rx.state is BusState.BUS_OFF and rx.error_frames == 1


class FullBuffer:
    """A bus whose transmit buffer is full for the first ``n`` sends."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.sent: list[Any] = []

    def send(self, msg: can.Message) -> None:
        if self.n > 0:
            self.n -= 1
            raise can.CanOperationError("Failed to transmit: No buffer space available", 105)
        self.sent.append(msg)

    def shutdown(self) -> None:
        pass


def test_a_full_buffer_is_retried_within_the_deadline_and_counted() -> None:
    import time

    t = Transport(FullBuffer(3), "fake")
    assert t.send(0x201, bytes(8), time.monotonic() + 1.0)
    assert (t.sent, t.send_retries, t.send_failures) == (1, 3, 0)


def test_a_send_that_cannot_go_out_in_time_is_a_counted_failure_not_a_crash() -> None:
    t = Transport(FullBuffer(10**9), "fake")
    assert not t.send(0x201, bytes(8), None)
    assert t.send_failures == 1 and "No buffer space" in t.last_send_error


@pytest.mark.parametrize("suffix", [".log", ".asc", ".blf"])
def test_can_log_round_trips_through_python_can(tmp_path: Path, suffix: str) -> None:
    path = tmp_path / f"run{suffix}"
    log = CanLog(path, "vcan0")
    log.write(0x181, bytes(range(8)), 1000.0, True)
    log.write(0x201, b"\x10\x00\x00\x00\x00\x00\x00\x00", 1000.01, False)
    log.close()
    frames = read_can_log(path)
    assert [(f.can_id, f.data) for f in frames] == [
        (0x181, bytes(range(8))),
        (0x201, b"\x10\x00\x00\x00\x00\x00\x00\x00"),
    ]
