"""config/cia402.dbc, the PDOs drivectl maps on a CiA 402 drive, against frames written by
hand from the mapping (little-endian, CANopen's byte order) and against cantools."""

from __future__ import annotations

from pathlib import Path

import cantools
from hypothesis import given
from hypothesis import strategies as st

from drivectl.codec.layout import compile_database
from drivectl.protocols.cia402_tables import HEARTBEAT, RPDO, SYNC, TPDO, mapping_entry

ROOT = Path(__file__).resolve().parents[2]
TEXT = (ROOT / "config/cia402.dbc").read_text()
LAYOUTS = compile_database(TEXT)
DB = cantools.database.load_string(TEXT, database_format="dbc")


def test_the_ids_are_node_1s_of_the_predefined_connection_set() -> None:
    ids = {name: layout.frame_id for name, layout in LAYOUTS.items()}
    assert ids == {
        "SYNC": SYNC,
        "EMCY": 0x081,
        "TPDO1": TPDO[0] + 1,
        "RPDO1": RPDO[0] + 1,
        "Heartbeat": HEARTBEAT + 1,
    }
    assert (LAYOUTS["TPDO1"].length, LAYOUTS["RPDO1"].length, LAYOUTS["SYNC"].length) == (6, 4, 0)


def test_tpdo1_statusword_and_velocity_actual_by_hand() -> None:
    # statusword 0x0237 (OPERATION ENABLED), velocity actual -1000 = 0xFFFFFC18: the two
    # mapped objects in mapping order, each little-endian
    frame = bytes.fromhex("370218fcffff")
    assert LAYOUTS["TPDO1"].unpack(frame) == [0x0237, -1000]
    assert LAYOUTS["TPDO1"].pack([0x0237, -1000]) == frame
    # 0x1A00's entries for that layout: 16 bits of 0x6041, then 32 of 0x606C
    assert [mapping_entry(0x6041, 0, 16), mapping_entry(0x606C, 0, 32)] == [
        0x60410010,
        0x606C0020,
    ]


def test_rpdo1_controlword_and_target_torque_by_hand() -> None:
    # enable operation 0x000F and a target torque of -250 per mille (0xFF06)
    frame = bytes.fromhex("0f0006ff")
    assert LAYOUTS["RPDO1"].unpack(frame) == [0x000F, -250]
    assert LAYOUTS["RPDO1"].pack([0x000F, -250]) == frame


def test_emcy_and_heartbeat_by_hand() -> None:
    # EMCY: error code 0x2310 (continuous over-current), error register 0x03, vendor bytes
    frame = bytes.fromhex("1023030102030405")
    assert LAYOUTS["EMCY"].unpack(frame) == [0x2310, 0x03, 0x0504030201]
    assert LAYOUTS["Heartbeat"].unpack(b"\x05") == [5]  # OPERATIONAL
    assert LAYOUTS["Heartbeat"].unpack(b"\x7f") == [0x7F]  # PRE-OPERATIONAL


def test_the_most_negative_raw_value_reads_as_not_available() -> None:
    # drivectl's codec's rule for signed signals (a drive reporting it is rejected)
    assert LAYOUTS["TPDO1"].unpack(bytes.fromhex("370200000080")) == "non_finite"
    assert LAYOUTS["RPDO1"].unpack(bytes.fromhex("0f000080")) == "non_finite"


@given(
    st.integers(0, 0xFFFF),
    st.integers(-(2**31) + 1, 2**31 - 1),
    st.integers(0, 0xFFFF),
    st.integers(-(2**15) + 1, 2**15 - 1),
)
def test_the_compiled_codec_agrees_with_cantools(
    status: int, velocity: int, control: int, torque: int
) -> None:
    tpdo = DB.get_message_by_name("TPDO1")
    frame = LAYOUTS["TPDO1"].pack([status, velocity])
    assert tpdo.encode({"Statusword": status, "Velocity_Actual": velocity}) == frame
    assert tpdo.decode(frame) == {"Statusword": status, "Velocity_Actual": velocity}
    rpdo = DB.get_message_by_name("RPDO1")
    frame = LAYOUTS["RPDO1"].pack([control, torque])
    assert rpdo.encode({"Controlword": control, "Target_Torque": torque}) == frame
    assert LAYOUTS["RPDO1"].unpack(frame) == [control, torque]
