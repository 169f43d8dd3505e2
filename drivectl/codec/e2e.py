"""End-to-end protection of one message stream: 4-bit alive counter and CRC-8.

As AUTOSAR E2E profile 1 does, the CRC covers a 16-bit data id (here the
frame's CAN id: low byte, then high byte) and then payload bytes 1..7; byte 0
carries the CRC itself.  A frame received on another node's id therefore
fails the CRC as well as the id check.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Sequence
from enum import StrEnum
from typing import Generic, TypeVar, cast

from drivectl.codec.crc import PayloadCrc
from drivectl.codec.layout import MessageLayout
from drivectl.errors import FrameError

COUNTER_MODULO = 16
T = TypeVar("T")


class Reason(StrEnum):
    """Why a received frame was rejected."""

    WRONG_ID = "wrong_id"
    WRONG_DLC = "wrong_dlc"
    BAD_CRC = "bad_crc"
    COUNTER_REPEAT = "counter_repeat"
    NON_FINITE = "non_finite"
    OUT_OF_RANGE = "out_of_range"


def _data_id(can_id: int) -> bytes:
    """The 16-bit data id the CRC covers first: the CAN id, low byte then high byte."""
    return bytes((can_id & 0xFF, (can_id >> 8) & 0xFF))


def _check_layout(layout: MessageLayout) -> tuple[int, int]:
    crc_i = layout.index("Crc")
    counter_i = layout.index("AliveCounter")
    crc_sig = layout.signals[crc_i]
    counter_sig = layout.signals[counter_i]
    if (crc_sig.shift, crc_sig.length) != (0, 8) or counter_sig.length != 4:
        raise FrameError(
            f'Expected Crc in byte 0 and a 4-bit AliveCounter in message "{layout.name}", '
            f"but got Crc at bit {crc_sig.shift} ({crc_sig.length} bits) and a "
            f"{counter_sig.length}-bit AliveCounter."
        )
    return crc_i, counter_i


class E2ESender:
    """Seals outgoing payloads: the next alive counter, then the CRC."""

    __slots__ = ("_counter_i", "_crc", "_crc_i", "_write", "can_id", "counter", "layout")

    def __init__(
        self, layout: MessageLayout, can_id: int, fields: Sequence[str] | None = None
    ) -> None:
        """``fields``: the signals ``send`` takes, in order (others 0)."""
        self.layout = layout
        self.can_id = can_id
        self._crc_i, self._counter_i = _check_layout(layout)
        self._crc = PayloadCrc(_data_id(can_id), layout.length)
        self._write = layout.writer([*(fields or ()), "AliveCounter"])
        self.counter = 0

    def seal(self, values: list[float]) -> bytes:
        """Pack values (Crc and AliveCounter slots are overwritten); FrameError if out of range."""
        values[self._crc_i] = 0
        values[self._counter_i] = self.counter
        return self._finish(self.layout.write_int(values))

    def send(self, *values: float) -> bytes:
        """Pack the values of ``fields`` (others 0); FrameError if out of range."""
        return self._finish(self._write(*values, self.counter))

    def _finish(self, raw: int) -> bytes:
        self.counter = (self.counter + 1) % COUNTER_MODULO
        return (raw | self._crc(raw)).to_bytes(self.layout.length, "little")


class E2EReceiver(Generic[T]):
    """Checks incoming frames; rejects and counts, never raises.

    Counter rule: a repeat (delta 0) is rejected; a delta of 2 ..
    ``max_counter_delta`` is accepted and counts the frames lost in between
    (the default 3 accepts two lost frames).  A delta above it is a jump: the
    frame passed every other check, so it is accepted, the stream
    resynchronizes on its counter and ``jumps`` counts it; how many frames
    were lost is not known (the counter wraps every 16), ``lost`` grows by
    at least ``delta - 1``.  A jump is lost frames, not an invalid one (as
    AUTOSAR E2E profile 1 tells WRONGSEQUENCE from a wrong CRC): the
    receiver's feedback timeout is what watches a stream that goes quiet,
    and ``rejected`` counts only frames that are wrong.
    ``read`` turns the checked frame (an integer) into values: by default the
    layout's list of every signal; a wire profile passes a typed reader.
    """

    __slots__ = (
        "_counter_shift",
        "_crc",
        "_length",
        "_read",
        "can_id",
        "jumps",
        "last_counter",
        "last_reason",
        "layout",
        "lost",
        "max_counter_delta",
        "rejected",
        "total_rejected",
    )

    def __init__(
        self,
        layout: MessageLayout,
        can_id: int,
        max_counter_delta: int = 3,
        read: Callable[[int], T | str] | None = None,
    ) -> None:
        if not 1 <= max_counter_delta < COUNTER_MODULO:
            raise ValueError(f"max_counter_delta must be in 1..15, got {max_counter_delta!r}")
        self.layout = layout
        self.can_id = can_id
        self.max_counter_delta = max_counter_delta
        _, counter_i = _check_layout(layout)
        self._counter_shift = layout.signals[counter_i].shift
        self._crc = PayloadCrc(_data_id(can_id), layout.length)
        self._length = layout.length
        self._read = read or cast("Callable[[int], T | str]", layout.read_int)
        self.last_counter: int | None = None
        self.rejected: Counter[Reason] = Counter()
        self.total_rejected = 0  # the sum of ``rejected``, kept for the per-sample path
        self.last_reason = Reason.WRONG_ID  # why the last rejected frame was (valid once one was)
        self.lost = 0
        self.jumps = 0  # counter steps above max_counter_delta (accepted, resynchronized)

    def resync(self) -> None:
        """Accept any counter on the next frame (after a deliberate pause)."""
        self.last_counter = None

    def _reject(self, reason: Reason) -> None:
        self.last_reason = reason
        self.rejected[reason] += 1
        self.total_rejected += 1

    def open(self, can_id: int, data: bytes | bytearray) -> T | None:
        """The frame's values, or None (and one more rejection counted)."""
        if can_id != self.can_id:
            self._reject(Reason.WRONG_ID)
            return None
        if len(data) != self._length:
            self._reject(Reason.WRONG_DLC)
            return None
        raw = int.from_bytes(data, "little")
        if self._crc(raw) != raw & 0xFF:
            self._reject(Reason.BAD_CRC)
            return None
        values = self._read(raw)
        if isinstance(values, str):
            self._reject(Reason(values))
            return None
        counter = (raw >> self._counter_shift) & 0xF
        last = self.last_counter
        if last is not None:
            delta = (counter - last) % COUNTER_MODULO
            if delta == 0:
                self._reject(Reason.COUNTER_REPEAT)
                return None
            if delta > self.max_counter_delta:
                self.jumps += 1
            self.lost += delta - 1
        self.last_counter = counter
        return values
