"""How much of a CAN bus a set of periodic frames takes, with worst-case bit stuffing.

Pure: frames and bitrates in, the load out.  A classic frame with an 11-bit id and n data
bytes has 47 + 8 n bits (SOF, id, RTR, IDE, r0, DLC, data, CRC, CRC delimiter, ACK, EOF
and the 3-bit interframe space); the 34 + 8 n bits from SOF to the end of the CRC are
stuffed, at worst one stuff bit after every 4 bits past the first:
floor((34 + 8 n - 1) / 4).  With a 29-bit id the header has 20 bits more (54 + 8 n
stuffed).  For 8 bytes: 111 bits unstuffed, 135 at worst (Davis, Burns, Bril, Lukkien,
"Controller Area Network (CAN) schedulability analysis", Real-Time Systems 35, 2007).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import NamedTuple


class PeriodicFrame(NamedTuple):
    """A frame some node sends at a steady rate."""

    name: str  # who sends what, for the report ("axis x: DriveFeedback")
    dlc: int  # data bytes (0 for an RTR request)
    rate_hz: float
    extended_id: bool = False


class Load(NamedTuple):
    share: float  # of the bus's capacity, 0..1 (and more, when it does not fit)
    bits_per_s: float
    # every frame's share, largest first
    contributors: tuple[tuple[str, float], ...]


def frame_bits(dlc: int, extended_id: bool = False) -> int:
    """Bits on the wire of one classic CAN frame at worst-case stuffing, interframe
    space included."""
    if not 0 <= dlc <= 8:
        raise ValueError(f"a classic CAN frame carries 0..8 bytes, got {dlc!r}")
    stuffed = (54 if extended_id else 34) + 8 * dlc
    return stuffed + 13 + (stuffed - 1) // 4


def bus_load(frames: Iterable[PeriodicFrame], bitrate_bps: float) -> Load:
    if not bitrate_bps > 0.0:
        raise ValueError(f"bitrate must be > 0 bit/s, got {bitrate_bps!r}")
    parts = [(f.name, frame_bits(f.dlc, f.extended_id) * f.rate_hz) for f in frames]
    total = sum(bits for _, bits in parts)
    ranked = sorted(parts, key=lambda p: -p[1])
    return Load(
        total / bitrate_bps,
        total,
        tuple((name, bits / bitrate_bps) for name, bits in ranked),
    )


def describe(load: Load, top: int = 3) -> str:
    """``41.2 % of the bus; largest: axis x: DriveFeedback 13.5 %, ...``."""
    largest = ", ".join(f"{name} {share * 100:.1f} %" for name, share in load.contributors[:top])
    return f"{load.share * 100:.1f} % of the bus; largest: {largest}"
