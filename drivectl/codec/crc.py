"""CRC-8/SAE-J1850: poly 0x1D, init 0xFF, no reflection, xor-out 0xFF.

Published check value: "123456789" -> 0x4B.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import cast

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


def payload_crc(prefix: bytes, length: int) -> Callable[[int], int]:
    """``crc(raw)``: CRC-8/SAE-J1850 over ``prefix`` then bytes 1 .. length-1 of the frame
    given as a little-endian integer (byte 0, the CRC's own slot, is ignored).

    The CRC without its xor-out is affine in the message bits, so it is the CRC of
    an all-zero payload xor one table lookup per byte position: generated once per
    stream as a single expression, no loop on the per-sample path.
    """
    constant = _register(_register(0xFF, prefix), bytes(length - 1)) ^ 0xFF
    tables = []
    for position in range(1, length):
        after = bytes(length - 1 - position)
        tables.append(tuple(_register(TABLE[v], after) for v in range(256)))
    terms = [f"t{p}[(raw >> {8 * (p + 1)}) & 0xff]" for p in range(length - 1)]
    source = "def crc(raw):\n    return " + " ^ ".join([repr(constant), *terms])
    scope: dict[str, object] = {f"t{p}": t for p, t in enumerate(tables)}
    exec(compile(source, "<payload crc>", "exec"), scope)
    return cast("Callable[[int], int]", scope["crc"])
