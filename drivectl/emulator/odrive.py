"""An emulated ODrive axis on CAN Simple (firmware 0.6 or 0.5), on the shared motor.

What the firmware does, as far as the loop can see it:

- the axis state machine: IDLE until Set_Axis_State(CLOSED_LOOP_CONTROL), which is
  refused (the axis stays IDLE) while an axis error is active; an error drops the axis to
  IDLE; Set_Axis_State(IDLE) disarms; Estop sets ESTOP_REQUESTED and disarms;
  Clear_Errors clears the errors (the axis stays where it is);
- control and input mode: torque control in passthrough is what the loop needs; any
  other pair set while the loop asks for closed loop is refused with an error bit
  (0.6 BAD_CONFIG, 0.5 CONTROLLER_FAILED) and the axis stays IDLE;
- Set_Input_Torque applies at the drive's next control cycle, a fraction of our period
  later: the motor's ``on_receipt`` latch (the torque acts from its arrival);
- Heartbeat (axis error, axis state) every ``heartbeat_period`` and
  Get_Encoder_Estimates (position integrated from the velocity, in turns; velocity in
  turns/s) every sample, float32 as the protocol lays them out;
- the watchdog: ``watchdog_samples`` without a feed in closed loop sets
  WATCHDOG_TIMER_EXPIRED and disarms.  ``watchdog_feed``: ``any`` frame to the node
  feeds it (0.5's ``do_command`` does), or ``setpoints`` only (Set_Input_*, as 0.6's
  examples use it; which frames count in 0.6 is not verified: a switch);
- RTR requests (or, on 0.5, an empty frame) of Heartbeat, Get_Encoder_Estimates,
  Get_Bus_Voltage_Current, Get_Iq and Get_Torques are answered at the next sample.

The scenario's faults on this protocol: ``drive_fault`` raises an axis error (0.6
DRV_FAULT, 0.5 MOTOR_FAILED) that stays until Clear_Errors; ``stop_publishing`` stops the
encoder estimates, ``stop_heartbeat`` the heartbeat, ``bus_silence`` everything both ways;
``corrupt_crc`` sends frames of the wrong length on the node's ids, ``nan_payload`` a nan
velocity; ``replay_counter`` repeats the last encoder frame (no counter: not detectable);
the motor's faults (drops, spikes, noise, stuck values, load steps) as for every drive.
"""

from __future__ import annotations

import math
from typing import Any

from drivectl.codec.layout import MessageLayout
from drivectl.config import Scenario
from drivectl.emulator.motor import DEFAULT_WATCHDOG_SAMPLES, EmulatedMotor
from drivectl.protocols.odrive import OdriveWire
from drivectl.protocols.odrive_tables import (
    CLOSED_LOOP_CONTROL,
    IDLE,
    PASSTHROUGH,
    TORQUE_CONTROL,
    message_ids,
)

FEEDS = ("any", "setpoints")
ERROR_BITS = {
    "0.6": {"watchdog": 0x1000000, "estop": 0x2000000, "drive": 0x20, "mode": 0x10},
    "0.5": {"watchdog": 0x800, "estop": 0x4000, "drive": 0x40, "mode": 0x200},
}
DEFAULT_MODES = (2, 1)  # velocity control, passthrough: the firmware's defaults
ANSWERED = ("Heartbeat", "Get_Encoder_Estimates", "Get_Bus_Voltage_Current", "Get_Iq")
BUS_VOLTAGE_V = 24.0


def make(
    scenario: Scenario, layouts: dict[str, MessageLayout], wire: OdriveWire, **options: Any
) -> OdriveEmulator:
    """The registry's entry: one ODrive axis on ``wire``'s node and firmware."""
    return OdriveEmulator(scenario, layouts, wire, **options)


class OdriveEmulator(EmulatedMotor):
    def __init__(
        self,
        scenario: Scenario,
        layouts: dict[str, MessageLayout],
        wire: OdriveWire,
        *,
        latch: str | None = None,
        watchdog_samples: int = DEFAULT_WATCHDOG_SAMPLES,
        watchdog_feed: str = "any",
        start_enabled: bool = False,
        seed: int | None = None,
    ) -> None:
        if watchdog_feed not in FEEDS:
            raise ValueError(f"watchdog_feed must be one of {FEEDS}, got {watchdog_feed!r}")
        # start_enabled is the drivectl drive's notion: an ODrive always starts IDLE
        super().__init__(
            scenario,
            latch=latch or "on_receipt",
            watchdog_samples=watchdog_samples,
            start_enabled=False,
            seed=seed,
        )
        self.wire = wire
        self.node_id = wire.node_id
        self.firmware = wire.firmware
        self.layouts = layouts
        self.ids = message_ids(wire.node_id)
        self._by_id = {i: name for name, i in self.ids.items()}
        for name in ("Get_Bus_Voltage_Current", "Get_Iq", "Get_Torques"):
            if name in layouts:
                self._by_id[wire.node_id << 5 | _command_id(layouts[name])] = name
                self.ids[name] = wire.node_id << 5 | _command_id(layouts[name])
        self._errors = ERROR_BITS[wire.firmware]
        self.watchdog_feed = watchdog_feed
        self.axis_state = IDLE
        self.axis_error = 0
        self.modes = DEFAULT_MODES
        self.position_turns = 0.0
        self._heartbeat_every = max(1, round(wire.heartbeat_period_s / self.ts))
        self._requests: list[str] = []  # RTR requests to answer at the next sample
        self._last_encoder: bytes | None = None
        self._drive_fault_seen = False

    # -- what the seam's runner and simulator use

    @property
    def receive_ids(self) -> tuple[int, ...]:
        return tuple(self._by_id)

    def publish(self) -> list[tuple[int, bytes]]:
        """Get_Encoder_Estimates every sample, the Heartbeat at its rate, answers to RTR."""
        now = self._now
        if "drive_fault" in now and not self._drive_fault_seen:
            self._drive_fault_seen = True
            self._error(self._errors["drive"])
        elif "drive_fault" not in now:
            self._drive_fault_seen = False
        if "bus_silence" in now:
            self._requests.clear()
            return []
        frames: list[tuple[int, bytes]] = []
        if self.k % self._heartbeat_every == 0 and "stop_heartbeat" not in now:
            frames.append(self._heartbeat_frame())  # (first: its state goes with the sample)
        measured = self.measurement()
        if measured is not None and "stop_publishing" not in now:
            frames.append(self._encoder_frame(measured[0]))
        for name in self._requests:
            frames.append(self._answer(name))
        self._requests.clear()
        if "corrupt_crc" in now:  # garbage on the node's ids: frames of the wrong length
            frames = [(i, d[:-1] if d else b"\xff") for i, d in frames]
        return frames

    def on_frame(self, can_id: int, data: bytes, t_s: float, remote: bool = False) -> None:
        name = self._by_id.get(can_id)
        if name is None or "bus_silence" in self._now:
            return
        if self.watchdog_feed == "any":
            self._since_command = 0
        if remote or (not data and self.firmware == "0.5" and name in ANSWERED):
            if name in ANSWERED or name == "Get_Torques":
                self._requests.append(name)
            return
        layout = self.layouts[name]
        if len(data) < layout.length:
            self.commands_rejected += 1
            return
        values = layout.unpack(data[: layout.length]) if layout.signals else []
        if isinstance(values, str):
            self.commands_rejected += 1
            return
        self._command(name, [float(v) for v in values], t_s)

    # -- the firmware

    def _command(self, name: str, values: list[float], t_s: float) -> None:
        if name == "Set_Input_Torque":
            self._since_command = 0
            if self.axis_state == CLOSED_LOOP_CONTROL:
                self._received = values[0]
                self._arrival_s = min(max(t_s - self.k * self.ts, 0.0), self.ts)
        elif name == "Set_Axis_State":
            self._request_state(int(values[0]))
        elif name == "Set_Controller_Mode":
            self.modes = (int(values[0]), int(values[1]))
        elif name == "Clear_Errors":
            self.axis_error = 0
            self.tripped = False
        elif name == "Estop":
            self._error(self._errors["estop"])

    def _request_state(self, state: int) -> None:
        if state == IDLE:
            self._disarm()
        elif state == CLOSED_LOOP_CONTROL:
            if self.axis_error:
                return  # refused while an error is active, as the firmware does
            if self.modes != (TORQUE_CONTROL, PASSTHROUGH):
                self._error(self._errors["mode"])
                return
            self.axis_state = CLOSED_LOOP_CONTROL
            self.enabled = True
            self._since_command = 0
        # calibration and other states: not emulated, the request is ignored

    def _error(self, bit: int) -> None:
        self.axis_error |= bit
        self._disarm()

    def _disarm(self) -> None:
        self.axis_state = IDLE
        self.enabled = False
        self._received = 0.0

    def _on_watchdog_trip(self) -> None:
        # (the motor's ``tripped`` stays set until Clear_Errors: the truth's column)
        self._error(self._errors["watchdog"])

    def advance(self) -> Any:
        truth = super().advance()
        self.position_turns += truth.velocity * self.ts / (2.0 * math.pi)
        return truth

    # -- frames

    def _frame(self, name: str, values: list[float]) -> tuple[int, bytes]:
        layout = self.layouts[name]
        return self.ids[name], layout.pack(values)

    def _encoder_frame(self, velocity_rad_s: float) -> tuple[int, bytes]:
        if "replay_counter" in self._now and self._last_encoder is not None:
            return self.ids["Get_Encoder_Estimates"], self._last_encoder
        turns_s = velocity_rad_s / (2.0 * math.pi)
        layout = self.layouts["Get_Encoder_Estimates"]
        raw = layout.pack([self.position_turns, 0.0])
        if "nan_payload" in self._now:
            data = raw[:4] + bytes.fromhex("0000c07f")  # a quiet nan
        else:
            data = layout.pack([self.position_turns, turns_s])
        self._last_encoder = data
        return self.ids["Get_Encoder_Estimates"], data

    def _heartbeat_frame(self) -> tuple[int, bytes]:
        layout = self.layouts["Heartbeat"]
        values: list[float] = [float(self.axis_error), float(self.axis_state)]
        values += [0.0] * (len(layout.signals) - 2)  # procedure result / flags, done flag
        return self._frame("Heartbeat", values)

    def _answer(self, name: str) -> tuple[int, bytes]:
        if name == "Heartbeat":
            return self._heartbeat_frame()
        if name == "Get_Encoder_Estimates":
            return self._encoder_frame(self.y_meas)
        if name == "Get_Bus_Voltage_Current":
            return self._frame(name, [BUS_VOLTAGE_V, abs(self.applied_now()) * 0.5])
        return self._frame(name, [self.applied_now(), self.applied_now()])  # Iq, Torques


def _command_id(layout: MessageLayout) -> int:
    return layout.frame_id & 0x1F
