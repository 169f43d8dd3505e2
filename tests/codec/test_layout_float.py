"""float32 signals (SIG_VALTYPE_ 1): decoded as floats, not as scaled integers."""

from __future__ import annotations

import pytest

from drivectl.codec.layout import compile_database
from drivectl.errors import FrameError

DBC = """VERSION ""
NS_ :
BS_:
BU_: A B
BO_ 16 Floats: 8 A
 SG_ Speed : 0|32@1+ (1,0) [-1000|1000] "rev/s" B
 SG_ Other : 32|32@1+ (1,0) [0|0] "" B
SIG_VALTYPE_ 16 Speed : 1;
SIG_VALTYPE_ 16 Other : 1;
"""


def layout():  # type: ignore[no-untyped-def]
    return compile_database(DBC)["Floats"]


def test_a_float_signal_is_the_float_its_bits_hold() -> None:
    # 1.5 is 0x3FC00000 and -2.0 is 0xC0000000 in IEEE-754 float32, little-endian here
    assert layout().unpack(bytes.fromhex("0000c03f000000c0")) == [1.5, -2.0]
    assert layout().pack([1.5, -2.0]) == bytes.fromhex("0000c03f000000c0")


def test_nan_infinity_and_out_of_range_are_refused() -> None:
    assert layout().unpack(bytes.fromhex("0000c07f00000000")) == "non_finite"  # nan
    assert layout().unpack(bytes.fromhex("000000000000807f")) == "non_finite"  # +inf
    # 1000.5 (0x447A2000) is outside the DBC's [-1000, 1000]
    assert layout().unpack(bytes.fromhex("00207a4400000000")) == "out_of_range"
    with pytest.raises(FrameError, match='signal "Speed"'):
        layout().pack([float("nan"), 0.0])


DOUBLE = """VERSION ""
NS_ :
BS_:
BU_: A B
BO_ 17 Double: 8 A
 SG_ Big : 0|64@1+ (1,0) [0|0] "" B
SIG_VALTYPE_ 17 Big : 2;
"""


def test_a_double_or_a_scaled_float_is_refused_at_compile_time() -> None:
    with pytest.raises(FrameError, match="float32"):
        compile_database(DOUBLE)
    with pytest.raises(FrameError, match="scale 1 and offset 0"):
        compile_database(DBC.replace("(1,0) [-1000|1000]", "(0.5,0) [-1000|1000]"))
