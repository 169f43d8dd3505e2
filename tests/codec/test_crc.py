from __future__ import annotations

from drivectl.codec.crc import crc8_sae_j1850


def test_published_check_value() -> None:
    assert crc8_sae_j1850(b"123456789") == 0x4B


def test_empty_and_zero_inputs() -> None:
    # init 0xFF and xor-out 0xFF: the empty message gives 0x00
    assert crc8_sae_j1850(b"") == 0x00
    assert crc8_sae_j1850(b"\x00") == 0x3B


def test_detects_every_single_bit_flip() -> None:
    data = bytes(range(9))
    crc = crc8_sae_j1850(data)
    for i in range(len(data) * 8):
        flipped = bytearray(data)
        flipped[i // 8] ^= 1 << (i % 8)
        assert crc8_sae_j1850(flipped) != crc
