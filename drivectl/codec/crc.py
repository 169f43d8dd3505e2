"""CRC-8/SAE-J1850: poly 0x1D, init 0xFF, no reflection, xor-out 0xFF.

Published check value: "123456789" -> 0x4B.
"""

from __future__ import annotations

POLY = 0x1D


def _table() -> tuple[int, ...]:
    rows = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ POLY) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        rows.append(crc)
    return tuple(rows)


TABLE = _table()


def crc8_sae_j1850(data: bytes | bytearray) -> int:
    crc = 0xFF
    table = TABLE
    for byte in data:
        crc = table[crc ^ byte]
    return crc ^ 0xFF
