"""How much of a CAN bus a set of periodic frames takes, with worst-case bit stuffing.

Pure: frames and bitrates in, the load out.  A classic frame with an 11-bit id and n data
bytes has 47 + 8 n bits (SOF, id, RTR, IDE, r0, DLC, data, CRC, CRC delimiter, ACK, EOF
and the 3-bit interframe space); the 34 + 8 n bits from SOF to the end of the CRC are
stuffed, at worst one stuff bit after every 4 bits past the first:
floor((34 + 8 n - 1) / 4).  With a 29-bit id the header has 20 bits more (54 + 8 n
stuffed).  For 8 bytes: 111 bits unstuffed, 135 at worst (Davis, Burns, Bril, Lukkien,
"Controller Area Network (CAN) schedulability analysis", Real-Time Systems 35, 2007).

A CAN FD frame with bit-rate switching (ISO 11898-1:2015) spends part of itself at the
nominal rate and part at the data rate, so its cost is a time, not a bit count
(``fd_frame_time_s``).  Nominal phase: SOF, id, RRS, IDE, FDF, res, BRS (17 bits for an
11-bit id, 36 for 29), dynamically stuffed at worst (4 and 8 bits more), and after the
data phase the CRC delimiter, ACK, ACK delimiter, EOF and interframe space (13 bits).
Data phase: ESI and DLC (5 bits) and the payload, dynamically stuffed at worst
(floor((5 + 8 n) / 4) bits), then the stuff count (4 bits) and the CRC (17 bits up to 16
bytes, 21 beyond) with their fixed stuff bits, one before the stuff count and one after
every 4 bits (6 and 7).  For 8 bytes: 34 bits nominal and 113 at the data rate; at
1 and 5 Mbit/s, 56.6 us against a classic frame's 135 us.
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


FD_PAYLOADS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)


def fd_frame_time_s(
    dlc: int, nominal_bps: float, data_bps: float, extended_id: bool = False
) -> float:
    """Seconds on the wire of one CAN FD frame with bit-rate switching, at worst-case
    stuffing, interframe space included (``dlc``: payload bytes, padded up to the next
    length CAN FD has)."""
    if dlc > FD_PAYLOADS[-1] or dlc < 0:
        raise ValueError(f"a CAN FD frame carries 0..64 bytes, got {dlc!r}")
    n = next(size for size in FD_PAYLOADS if size >= dlc)
    header = 36 if extended_id else 17
    nominal = header + (header - 1) // 4 + 13
    data = 5 + 8 * n
    crc, fixed = (17, 6) if n <= 16 else (21, 7)
    data_phase = data + data // 4 + 4 + crc + fixed
    return nominal / nominal_bps + data_phase / data_bps


def bus_load(
    frames: Iterable[PeriodicFrame], bitrate_bps: float, data_bitrate_bps: float | None = None
) -> Load:
    """The share of the bus ``frames`` take: classic frames at ``bitrate_bps``, or, with
    ``data_bitrate_bps``, CAN FD frames with bit-rate switching (``bits_per_s`` is then
    the equivalent at the nominal rate)."""
    if not bitrate_bps > 0.0:
        raise ValueError(f"bitrate must be > 0 bit/s, got {bitrate_bps!r}")
    if data_bitrate_bps is not None and not data_bitrate_bps > 0.0:
        raise ValueError(f"data bitrate must be > 0 bit/s, got {data_bitrate_bps!r}")
    parts = []
    for f in frames:
        if data_bitrate_bps is None:
            seconds = frame_bits(f.dlc, f.extended_id) / bitrate_bps
        else:
            seconds = fd_frame_time_s(f.dlc, bitrate_bps, data_bitrate_bps, f.extended_id)
        parts.append((f.name, seconds * f.rate_hz))
    share = sum(busy for _, busy in parts)
    ranked = sorted(parts, key=lambda p: -p[1])
    return Load(share, share * bitrate_bps, tuple(ranked))


def frame_times_s(bitrate_bps: float, data_bitrate_bps: float | None = None) -> tuple[float, ...]:
    """A data frame's time on the bus by its length in bytes (index 0..8 classic, 0..64 CAN
    FD): what the daemon adds up per frame it sees for the measured load."""
    if data_bitrate_bps is None:
        return tuple(frame_bits(n) / bitrate_bps for n in range(9))
    return tuple(fd_frame_time_s(n, bitrate_bps, data_bitrate_bps) for n in range(65))


def describe(load: Load, top: int = 3) -> str:
    """``41.2 % of the bus; largest: axis x: DriveFeedback 13.5 %, ...``."""
    largest = ", ".join(f"{name} {share * 100:.1f} %" for name, share in load.contributors[:top])
    return f"{load.share * 100:.1f} % of the bus; largest: {largest}"
