"""drivectl's emulated drive: the motor (``motor.EmulatedMotor``) on drivectl's protocol.

Per sample it publishes DriveFeedback (velocity, enabled, fault and watchdog bits, the
latch mode and input delay it applies) sealed with counter and CRC; it takes
TorqueCommand frames (torque, enable).  A tripped watchdog is acknowledged by a command
with enable off; the scenario's wire faults corrupt the CRC, replay a counter or send the
"not available" value.
"""

from __future__ import annotations

from typing import Any

from drivectl.codec import LATCH_MODES, DrivectlProfile
from drivectl.codec.crc import crc8_sae_j1850
from drivectl.codec.layout import MessageLayout
from drivectl.config import FaultSpec, Scenario
from drivectl.emulator.motor import DEFAULT_WATCHDOG_SAMPLES, EmulatedMotor, Truth
from drivectl.protocols.drivectl import DrivectlWire

__all__ = ["DriveEmulator", "Truth", "make"]


def make(
    scenario: Scenario, layouts: dict[str, MessageLayout], wire: DrivectlWire, **options: Any
) -> DriveEmulator:
    """The registry's entry: drivectl's drive on ``wire``'s node."""
    profile = DrivectlProfile(layouts, wire.node_id, wire.max_counter_delta)
    return DriveEmulator(scenario, profile, **options)


class DriveEmulator(EmulatedMotor):
    def __init__(
        self,
        scenario: Scenario,
        profile: DrivectlProfile,
        *,
        latch: str | None = None,
        watchdog_samples: int = DEFAULT_WATCHDOG_SAMPLES,
        start_enabled: bool = False,
        seed: int | None = None,
    ) -> None:
        super().__init__(
            scenario,
            latch=latch,
            watchdog_samples=watchdog_samples,
            start_enabled=start_enabled,
            seed=seed,
        )
        self.profile = profile
        self.node_id = profile.node_id
        self._last_frame: bytes | None = None
        self._latch_index = LATCH_MODES.index(self.latch)
        self._feedback_id = profile.feedback_id

    @property
    def receive_ids(self) -> tuple[int, ...]:
        return (self.profile.command_id,)

    def publish(self) -> list[tuple[int, bytes]]:
        """The frames the drive sends at t_k."""
        frame = self.feedback()
        return [] if frame is None else [frame]

    def feedback(self) -> tuple[int, bytes] | None:
        """The DriveFeedback frame of sample k, or None when a fault keeps it off the bus."""
        measured = self.measurement()
        if measured is None:
            return None
        y, fault = measured
        data = self.profile.encode_feedback_values(  # the fields of DriveFeedback
            min(max(y, -20000.0), 20000.0),
            self.enabled and not fault,
            fault,
            self.tripped,
            False,  # torque_limited
            self.input_delay_samples,
            self._latch_index,
        )
        now = self._now
        if now:
            data = self._faulty_frame(now, data)
        self._last_frame = data
        return self._feedback_id, data

    def _faulty_frame(self, now: dict[str, FaultSpec], data: bytes) -> bytes:
        if "replay_counter" in now and self._last_frame is not None:
            return self._last_frame
        if "corrupt_crc" in now:
            return bytes([data[0] ^ 0x5A]) + data[1:]
        if "nan_payload" in now:
            raw = bytearray(data)
            raw[2:6] = (-(2**31)).to_bytes(4, "little", signed=True)  # "not available"
            fid = self._feedback_id
            raw[0] = crc8_sae_j1850(bytes([fid & 0xFF, fid >> 8]) + raw[1:])
            return bytes(raw)
        return data

    def on_frame(self, can_id: int, data: bytes, t_s: float, remote: bool = False) -> None:
        """A frame received at ``t_s`` (seconds since t_0); drivectl's drive answers no
        RTR requests (``remote`` frames are ignored)."""
        if remote:
            return
        if can_id != self.profile.command_id or self._active("bus_silence"):
            return
        cmd = self.profile.decode_command(can_id, data)
        if cmd is None:
            self.commands_rejected += 1
            return
        self.command(cmd.torque_nm, cmd.enable, t_s)
