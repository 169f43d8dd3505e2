"""End-to-end protection of one message stream: 4-bit alive counter and CRC-8.

As AUTOSAR E2E profile 1 does, the CRC covers a 16-bit data id (here the
frame's CAN id: low byte, then high byte) and then payload bytes 1..7; byte 0
carries the CRC itself.  A frame received on another node's id therefore
fails the CRC as well as the id check.
"""

from __future__ import annotations

from collections import Counter
from enum import StrEnum

from drivectl.codec.crc import TABLE
from drivectl.codec.layout import MessageLayout
from drivectl.errors import FrameError

COUNTER_MODULO = 16


class Reason(StrEnum):
    """Why a received frame was rejected."""

    WRONG_ID = "wrong_id"
    WRONG_DLC = "wrong_dlc"
    BAD_CRC = "bad_crc"
    COUNTER_REPEAT = "counter_repeat"
    COUNTER_JUMP = "counter_jump"
    NON_FINITE = "non_finite"
    OUT_OF_RANGE = "out_of_range"


def _seed(can_id: int) -> int:
    """The CRC state after the data id bytes (computed once per stream)."""
    crc = 0xFF
    for byte in (can_id & 0xFF, (can_id >> 8) & 0xFF):
        crc = TABLE[crc ^ byte]
    return crc


def _crc(seed: int, data: bytes | bytearray) -> int:
    crc = seed
    table = TABLE
    for i in range(1, len(data)):
        crc = table[crc ^ data[i]]
    return crc ^ 0xFF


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

    __slots__ = ("_counter_i", "_crc_i", "_seed", "can_id", "counter", "layout")

    def __init__(self, layout: MessageLayout, can_id: int) -> None:
        self.layout = layout
        self.can_id = can_id
        self._crc_i, self._counter_i = _check_layout(layout)
        self._seed = _seed(can_id)
        self.counter = 0

    def seal(self, values: list[float]) -> bytes:
        """Pack values (Crc and AliveCounter slots are overwritten); FrameError if out of range."""
        values[self._crc_i] = 0
        values[self._counter_i] = self.counter
        data = self.layout.pack(values)
        self.counter = (self.counter + 1) % COUNTER_MODULO
        return _crc(self._seed, data).to_bytes(1, "little") + data[1:]


class E2EReceiver:
    """Checks incoming frames; rejects and counts, never raises.

    Counter rule: a repeat (delta 0) is rejected; a delta above
    ``max_counter_delta`` is rejected as a jump and the stream resynchronizes
    on it; a delta of 2 .. max_counter_delta is accepted and counts the
    frames lost in between (the default 3 accepts two lost frames).
    """

    __slots__ = (
        "_counter_i",
        "_crc_i",
        "_seed",
        "can_id",
        "last_counter",
        "layout",
        "lost",
        "max_counter_delta",
        "rejected",
        "total_rejected",
    )

    def __init__(self, layout: MessageLayout, can_id: int, max_counter_delta: int = 3) -> None:
        if not 1 <= max_counter_delta < COUNTER_MODULO:
            raise ValueError(f"max_counter_delta must be in 1..15, got {max_counter_delta!r}")
        self.layout = layout
        self.can_id = can_id
        self.max_counter_delta = max_counter_delta
        self._crc_i, self._counter_i = _check_layout(layout)
        self._seed = _seed(can_id)
        self.last_counter: int | None = None
        self.rejected: Counter[Reason] = Counter()
        self.total_rejected = 0  # the sum of ``rejected``, kept for the per-sample path
        self.lost = 0

    def resync(self) -> None:
        """Accept any counter on the next frame (after a deliberate pause)."""
        self.last_counter = None

    def open(self, can_id: int, data: bytes | bytearray) -> list[float] | None:
        """The frame's physical values, or None (and one more rejection counted)."""
        if can_id != self.can_id:
            self.rejected[Reason.WRONG_ID] += 1
            self.total_rejected += 1
            return None
        if len(data) != self.layout.length:
            self.rejected[Reason.WRONG_DLC] += 1
            self.total_rejected += 1
            return None
        if _crc(self._seed, data) != data[0]:
            self.rejected[Reason.BAD_CRC] += 1
            self.total_rejected += 1
            return None
        values = self.layout.unpack(data)
        if isinstance(values, str):
            self.rejected[Reason(values)] += 1
            self.total_rejected += 1
            return None
        counter = int(values[self._counter_i])
        last = self.last_counter
        if last is not None:
            delta = (counter - last) % COUNTER_MODULO
            if delta == 0:
                self.rejected[Reason.COUNTER_REPEAT] += 1
                self.total_rejected += 1
                return None
            if delta > self.max_counter_delta:
                self.rejected[Reason.COUNTER_JUMP] += 1
                self.total_rejected += 1
                self.last_counter = counter
                return None
            self.lost += delta - 1
        self.last_counter = counter
        return values
