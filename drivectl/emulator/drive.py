"""The emulated drive: motor, encoder, command latching and the command watchdog.

No I/O and no clock: the shell calls ``feedback()`` at t_k, ``on_frame()``
for each frame received with its time since t_0, and ``advance()`` at the
deadline t_k+1.  Latch modes:

- ``lockstep``: the command received during (t_k, t_k+1) acts over
  [t_k, t_k+1), the lesson's timing (hardware-in-the-loop style);
- ``next_sample``: a command received during (t_k, t_k+1] acts over
  [t_k+1, t_k+2), an exact sample of delay; ``input_delay_samples`` n > 1
  queues it n - 1 samples more;
- ``on_receipt``: the command acts from its arrival time; the motor ODE is
  integrated exactly over the two pieces of the interval.

When no command arrives in a sample the drive holds the last one; after
``watchdog_samples`` without a valid command it trips: torque 0, enabled off,
the watchdog bit set, until a command with enable off acknowledges it (then a
command with enable on enables the drive again).

Noise is drawn from ``default_rng(seed)`` as the scenario schema says: first
y_meas[0], then per sample the process noise of y[k+1] and the measurement
noise of y_meas[k+1].
"""

from __future__ import annotations

from collections import deque
from typing import Any, NamedTuple

import numpy as np

from drivectl.codec import LATCH_MODES, DrivectlProfile
from drivectl.codec.crc import crc8_sae_j1850
from drivectl.codec.layout import MessageLayout
from drivectl.config import FaultSpec, Scenario
from drivectl.config_service import WireConfig
from drivectl.core.zoh import DiscretePlant, discretize
from drivectl.fast import new_record
from drivectl.plant import MotorSegment, PlantSchedule, quantize

DEFAULT_WATCHDOG_SAMPLES = 3
NOISE_BLOCK = 4096


def make(
    scenario: Scenario, layouts: dict[str, MessageLayout], wire: WireConfig, **options: Any
) -> DriveEmulator:
    """The registry's entry: drivectl's drive on ``wire``'s node."""
    profile = DrivectlProfile(layouts, wire.node_id, wire.max_counter_delta)
    return DriveEmulator(scenario, profile, **options)


def default_latch(input_delay_samples: int) -> str:
    return "lockstep" if input_delay_samples == 0 else "next_sample"


class Truth(NamedTuple):
    """Ground truth of sample k."""

    time_s: float
    velocity: float  # y[k], true
    velocity_measured: float  # y_meas[k], what the feedback frame carried
    applied_torque: float  # v[k], acting over [t_k, t_k+1)
    plant: DiscretePlant  # (a, b, d) in force at t_k
    enabled: bool
    watchdog_tripped: bool


class DriveEmulator:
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
        plant = scenario.plant
        self.latch = latch or default_latch(plant.input_delay_samples)
        if self.latch not in LATCH_MODES[:3]:
            raise ValueError(f"latch must be one of {LATCH_MODES[:3]}, got {self.latch!r}")
        if self.latch == "lockstep" and plant.input_delay_samples > 0:
            raise ValueError("latch lockstep applies commands without delay: input_delay_samples 0")
        self.input_delay_samples = (
            max(1, plant.input_delay_samples) if self.latch == "next_sample" else 0
        )
        self.scenario = scenario
        self.profile = profile
        self.ts = scenario.sample_time_s
        self.schedule = PlantSchedule(plant.segments, self.ts)
        self.segments = plant.segments
        self.watchdog_samples = watchdog_samples
        self._rng = np.random.default_rng(scenario.seed if seed is None else seed)
        self._z: list[float] = []
        self._z_next = 0
        self._sigma_m = plant.measurement_noise_std
        self._sigma_p = plant.process_noise_std
        self._q = plant.encoder_quantum
        self.k = 0
        self.y = 0.0
        self.y_meas = self._measure(self.y)
        self.enabled = start_enabled
        self.tripped = False
        self.torque = 0.0  # acting now (next_sample, on_receipt: decided before the interval)
        self._last_command = 0.0  # the last commanded torque (held when none arrives)
        self._received: float | None = None  # a command received during this sample
        self._arrival_s = 0.0  # on_receipt: its arrival time within the sample
        self._queue: deque[float] = deque([0.0] * (self.input_delay_samples - 1))
        self._since_command = 0
        self.commands_rejected = 0
        self.faults = scenario.faults
        self._fault_rng = np.random.default_rng((scenario.seed if seed is None else seed) + 1)
        self._stuck: float | None = None
        self._last_frame: bytes | None = None
        self._now: dict[str, FaultSpec] = {}
        self._latch_index = LATCH_MODES.index(self.latch)
        self._feedback_id = profile.feedback_id
        self._update_active()

    # -- the wire

    def _active(self, kind: str) -> FaultSpec | None:
        """The first fault of this kind active in sample k (``_now``, updated per sample)."""
        return self._now.get(kind)

    def _update_active(self) -> None:
        if self.faults:
            t = self.k * self.ts
            # reversed: where two faults of a kind overlap, the first listed wins
            self._now = {f.kind: f for f in reversed(self.faults) if f.active(t, self.ts)}

    def feedback(self) -> tuple[int, bytes] | None:
        """The DriveFeedback frame of sample k, or None when a fault keeps it off the bus."""
        now = self._now
        y = self.y_meas
        fault = False
        if now:
            faulty = self._faulty_measurement(now, y)
            if faulty is None:
                return None
            y, fault = faulty
        else:
            self._stuck = None
        data = self.profile.encode_feedback_values(  # the fields of DriveFeedback
            min(max(y, -20000.0), 20000.0),
            self.enabled and not fault,
            fault,
            self.tripped,
            False,  # torque_limited
            self.input_delay_samples,
            self._latch_index,
        )
        if now:
            data = self._faulty_frame(now, data)
        self._last_frame = data
        return self._feedback_id, data

    def publish(self) -> list[tuple[int, bytes]]:
        """The frames the drive sends at t_k."""
        frame = self.feedback()
        return [] if frame is None else [frame]

    @property
    def receive_ids(self) -> tuple[int, ...]:
        return (self.profile.command_id,)

    def _faulty_measurement(self, now: dict[str, FaultSpec], y: float) -> tuple[float, bool] | None:
        """The velocity to publish and the drive-fault bit under the active faults, or None."""
        if "stop_publishing" in now or "bus_silence" in now:
            return None
        drop = now.get("drop_frames")
        if drop is not None and self._fault_rng.random() < drop.probability:
            return None
        if "stuck_value" in now:
            if self._stuck is None:
                self._stuck = y
            y = self._stuck
        else:
            self._stuck = None
        noise = now.get("noise_burst")
        if noise is not None:
            y += noise.magnitude * float(self._fault_rng.standard_normal())
        spike = now.get("velocity_spike")
        if spike is not None:
            y += spike.magnitude
        return y, "drive_fault" in now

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

    def on_frame(self, can_id: int, data: bytes, t_s: float) -> None:
        """A frame received at ``t_s`` (seconds since t_0)."""
        if can_id != self.profile.command_id or self._active("bus_silence"):
            return
        cmd = self.profile.decode_command(can_id, data)
        if cmd is None:
            self.commands_rejected += 1
            return
        self._since_command = 0
        if not cmd.enable:
            self.enabled = False
            self.tripped = False  # acknowledged
            torque = 0.0
        elif self.tripped:
            torque = 0.0
        else:
            self.enabled = True
            torque = cmd.torque_nm
        self._received = torque
        self._arrival_s = min(max(t_s - self.k * self.ts, 0.0), self.ts)

    # -- time

    def applied_now(self) -> float:
        """The torque acting at the start of [t_k, t_k+1) given the commands received so far."""
        if not self.enabled or self.tripped or self._active("drive_fault"):
            return 0.0
        if self.latch == "lockstep":
            return self._last_command if self._received is None else self._received
        return self.torque

    def now(self) -> Truth:
        """The ground truth of sample k so far (the last sample of a run, not integrated)."""
        t = self.k * self.ts
        return new_record(
            Truth,
            (
                t,
                self.y,
                self.y_meas,
                self.applied_now(),
                self.schedule.at(t),
                self.enabled,
                self.tripped,
            ),
        )

    def advance(self) -> Truth:
        """Integrate the motor over [t_k, t_k+1), then measure y[k+1]; the ground truth of
        sample k (kept by whoever wants it: the emulator holds none, whatever the run's
        length)."""
        truth = self.now()
        t, y, _, applied, plant, _, _ = truth
        if self.latch == "on_receipt" and self._received is not None and self.enabled:
            y_next = self._two_pieces(t, self._arrival_s, applied, self._received)
        else:
            y_next = plant.a * y + plant.b * applied + plant.d
        load = self._active("load_step")
        if load is not None:
            y_next += self._segment_at(t).load_offset(load.magnitude, self.ts)
        self.y = y_next + self._sigma_p * self._normal()
        self.y_meas = self._measure(self.y)
        self._latch_for_next_sample()
        self.k += 1
        self._update_active()
        return truth

    def _latch_for_next_sample(self) -> None:
        if self._received is None:
            self._since_command += 1
            if self._since_command >= self.watchdog_samples and self.enabled:
                self.tripped = True
                self.enabled = False
        else:
            self._since_command = 0
            self._last_command = self._received
        if self.latch == "next_sample":
            self._queue.append(self._last_command)
            self.torque = self._queue.popleft()
        else:
            self.torque = self._last_command
        if not self.enabled or self.tripped:
            self.torque = 0.0
            self._last_command = 0.0
            self._queue = deque([0.0] * (self.input_delay_samples - 1))
        self._received = None

    def _two_pieces(self, t: float, t_in: float, before: float, after: float) -> float:
        """Exact integration over [t, t + t_in) with ``before``, then the rest with ``after``."""
        seg = self._segment_at(t)
        y = self.y
        for dt, torque in ((t_in, before), (self.ts - t_in, after)):
            if dt <= 0.0:
                continue
            p = discretize(
                seg.inertia_kg_m2,
                seg.viscous_friction_nm_s,
                seg.torque_constant_nm,
                seg.load_torque_nm,
                dt,
            )
            y = p.a * y + p.b * torque + p.d
        return y

    def _segment_at(self, t: float) -> MotorSegment:
        return self.segments[self.schedule.index_at(t)]

    def _normal(self) -> float:
        """The next standard normal draw; drawn in blocks (the same sequence as one by one)."""
        if self._z_next >= len(self._z):
            self._z = self._rng.standard_normal(NOISE_BLOCK).tolist()
            self._z_next = 0
        z = self._z[self._z_next]
        self._z_next += 1
        return z

    def _measure(self, y: float) -> float:
        return quantize(y + self._sigma_m * self._normal(), self._q)
