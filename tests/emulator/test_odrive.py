"""The emulated ODrive, driven by an independent client: cantools with the DBC encodes the
commands and decodes what the emulator sends (not drivectl's protocol module)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import cantools
import pytest

from drivectl.codec.layout import compile_database
from drivectl.config import FaultSpec, load_scenario
from drivectl.emulator.odrive import OdriveEmulator
from drivectl.protocols.odrive import OdriveWire

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = load_scenario(ROOT / "config/scenarios/lesson.yaml")
TS = SCENARIO.sample_time_s


class Client:
    """ODrive's own way of talking to an axis: cantools messages on node ``node``."""

    def __init__(self, firmware: str = "0.6", node: int = 2, **emu: object) -> None:
        text = (ROOT / f"config/odrive-cansimple-{firmware}.dbc").read_text()
        self.db = cantools.database.load_string(text, database_format="dbc")
        self.node = node
        wire = OdriveWire(firmware=firmware, node_id=node, heartbeat_period_s=2 * TS)
        scenario = dataclasses.replace(SCENARIO, faults=emu.pop("faults", ()))  # type: ignore[arg-type]
        self.emu = OdriveEmulator(scenario, compile_database(text), wire, **emu)  # type: ignore[arg-type]
        self.t = 0.0

    def send(self, name: str, remote: bool = False, **signals: float) -> None:
        m = self.db.get_message_by_name(name)
        data = m.encode(signals) if m.signals and not remote else b""
        self.emu.on_frame(self.node << 5 | m.frame_id, data, self.t, remote=remote)

    def step(self) -> dict[str, dict[str, float]]:
        """One sample: what the drive sent, decoded by cantools; then the motor advances."""
        got = {}
        for can_id, data in self.emu.publish():
            assert can_id >> 5 == self.node
            msg = self.db.get_message_by_frame_id(can_id & 0x1F)
            got[msg.name] = msg.decode(data)
        self.emu.advance()
        self.t += TS
        return got

    def closed_loop(self) -> None:
        self.send("Set_Controller_Mode", Control_Mode=1, Input_Mode=1)
        self.send("Set_Axis_State", Axis_Requested_State=8)


def test_heartbeat_and_encoder_estimates_at_their_rates() -> None:
    c = Client()
    seen = [set(c.step()) for _ in range(4)]
    assert seen == [
        {"Heartbeat", "Get_Encoder_Estimates"},
        {"Get_Encoder_Estimates"},
        {"Heartbeat", "Get_Encoder_Estimates"},
        {"Get_Encoder_Estimates"},
    ]


def test_closed_loop_only_in_torque_passthrough_and_torque_moves_the_motor() -> None:
    c = Client()
    c.send("Set_Axis_State", Axis_Requested_State=8)  # default modes: velocity control
    hb = c.step()["Heartbeat"]
    assert hb["Axis_State"] == 1 and hb["Axis_Error"] == 0x10  # BAD_CONFIG, stays IDLE
    c.send("Clear_Errors", Identify=0)
    c.closed_loop()
    for _ in range(20):
        c.send("Set_Input_Torque", Input_Torque=0.5)
        got = c.step()
    assert c.emu.axis_state == 8
    assert got["Get_Encoder_Estimates"]["Vel_Estimate"] > 0.1  # turns/s, accelerating
    assert got["Get_Encoder_Estimates"]["Pos_Estimate"] > 0.0  # integrated


def test_a_request_is_refused_while_an_error_is_active_until_clear_errors() -> None:
    c = Client(firmware="0.5")
    c.closed_loop()
    c.send("Estop")
    hb = c.step()["Heartbeat"]
    assert (hb["Axis_Error"], hb["Axis_State"]) == (0x4000, 1)  # ESTOP_REQUESTED, IDLE
    c.send("Set_Axis_State", Axis_Requested_State=8)
    assert c.emu.axis_state == 1  # refused
    c.send("Clear_Errors")
    c.send("Set_Axis_State", Axis_Requested_State=8)
    assert c.emu.axis_state == 8


@pytest.mark.parametrize(("feed", "tripped"), [("any", False), ("setpoints", True)])
def test_the_watchdog_and_what_feeds_it(feed: str, tripped: bool) -> None:
    c = Client(watchdog_samples=3, watchdog_feed=feed)
    c.closed_loop()
    for _ in range(6):  # no setpoints, but frames to the node (a mode request) each sample
        c.send("Set_Controller_Mode", Control_Mode=1, Input_Mode=1)
        c.step()
    error = 0x1000000  # WATCHDOG_TIMER_EXPIRED (0.6)
    assert bool(c.emu.axis_error & error) is tripped
    assert c.emu.axis_state == (1 if tripped else 8)


def test_rtr_requests_are_answered_at_the_next_sample() -> None:
    c = Client()
    c.step()
    c.send("Get_Bus_Voltage_Current", remote=True)
    got = c.step()
    assert got["Get_Bus_Voltage_Current"]["Bus_Voltage"] == pytest.approx(24.0)


def test_an_injected_drive_fault_is_an_axis_error_that_stays_until_cleared() -> None:
    c = Client(faults=(FaultSpec("drive_fault", 2 * TS, 0.0),))
    c.closed_loop()
    heartbeats = []
    for _ in range(4):
        c.send("Set_Input_Torque", Input_Torque=0.1)
        heartbeats += [m for name, m in c.step().items() if name == "Heartbeat"]
    assert c.emu.axis_state == 1 and c.emu.axis_error == 0x20  # DRV_FAULT
    assert heartbeats[-1]["Axis_Error"] == 0x20  # and the heartbeat says so
    assert c.emu.applied_now() == 0.0
    c.send("Clear_Errors", Identify=0)
    assert c.emu.axis_error == 0


def test_float32_payloads_exactly_as_laid_out() -> None:
    c = Client()
    c.closed_loop()
    c.send("Set_Input_Torque", Input_Torque=0.25)
    for can_id, data in c.emu.publish():
        if can_id & 0x1F == 0x09:
            vel = c.db.get_message_by_name("Get_Encoder_Estimates").decode(data)["Vel_Estimate"]
            assert data[4:8] == bytes.fromhex(__import__("struct").pack("<f", vel).hex())
            assert math.isfinite(vel)
