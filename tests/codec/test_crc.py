from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from drivectl.codec.crc import PayloadCrc, crc8_sae_j1850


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


@given(data=st.binary(min_size=1, max_size=8), data_id=st.integers(0, 0x7FF))
def test_payload_crc_is_the_crc_of_the_data_id_then_bytes_1_on(data: bytes, data_id: int) -> None:
    prefix = bytes((data_id & 0xFF, data_id >> 8))
    crc = PayloadCrc(prefix, len(data))
    assert crc(int.from_bytes(data, "little")) == crc8_sae_j1850(prefix + data[1:])
