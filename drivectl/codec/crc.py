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


def _register(start: int, data: bytes | bytearray) -> int:
    crc = start
    for byte in data:
        crc = TABLE[crc ^ byte]
    return crc


class PayloadCrc:
    """``crc(raw)``: CRC-8/SAE-J1850 over ``prefix`` then bytes 1 .. length-1 of the frame
    given as a little-endian integer (byte 0, the CRC's own slot, is ignored).

    The CRC without its xor-out is affine in the message bits, so it is the CRC of
    an all-zero payload xor one table lookup per byte position: no dependency from
    byte to byte, and a loop that mypyc compiles to a few instructions a byte.
    """

    __slots__ = ("_constant", "_tables")

    def __init__(self, prefix: bytes, length: int) -> None:
        self._constant = _register(_register(0xFF, prefix), bytes(length - 1)) ^ 0xFF
        self._tables = tuple(
            tuple(_register(TABLE[v], bytes(length - 1 - position)) for v in range(256))
            for position in range(1, length)
        )

    def __call__(self, raw: int) -> int:
        crc = self._constant
        shift = 8
        for table in self._tables:
            crc ^= table[(raw >> shift) & 0xFF]
            shift += 8
        return crc
