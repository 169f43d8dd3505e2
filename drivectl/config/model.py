"""The validated config as frozen dataclasses, and the choices as enums (no YAML here).

``drivectl.config.load`` builds them from YAML files; everything else takes them as values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from enum import StrEnum
from typing import ClassVar

from drivectl.config.service import ServiceConfig
from drivectl.core.reference import ReferenceProfile
from drivectl.core.zoh import DiscretePlant, ParameterBox, PhysicalRanges, implied_motor, resample
from drivectl.errors import ConfigError
from drivectl.plant import Mechanics, MotorSegment


class EstimatorKind(StrEnum):
    NORMALIZED_GRADIENT = "normalized_gradient"  # the lesson's law
    RLS = "rls"  # recursive least squares (the default)


# rls's blocks hold at most this many samples: the mean of more is so much less noisy that
# one block's misfit after an abrupt change reads as overwhelming evidence and the
# full-spread twin overfits it (measured: joint-1ms at 1 ms, 10 samples 5.9x the oracle,
# 6 samples 2.8x; README, "Fast sampling")
MAX_BLOCK_SAMPLES = 6


@dataclass(frozen=True, slots=True)
class GradientConfig:
    """``estimator.kind: normalized_gradient``: the lesson's law."""

    dead_zone: float  # no adaptation while |prediction error| <= this
    initial: DiscretePlant
    bounds: ParameterBox
    # the continuous motor's ranges the bounds came from (None: bounds given as a, b, d)
    physical: PhysicalRanges | None = None
    gain: float = 0.55  # gamma, 0 < gamma < 2
    normalization: float = 1.0  # delta > 0
    rest_speed_rad_s: float | None = None  # see RlsConfig
    kind: ClassVar[EstimatorKind] = EstimatorKind.NORMALIZED_GRADIENT

    @property
    def rest_speed(self) -> float:
        return rest_speed(self.rest_speed_rad_s, self.dead_zone)


@dataclass(frozen=True, slots=True)
class RlsConfig:
    """``estimator.kind: rls``: recursive least squares with forgetting (the default)."""

    dead_zone: float  # the noise level's prior (then learnt online)
    initial: DiscretePlant
    bounds: ParameterBox
    physical: PhysicalRanges | None = None
    memory_s: float = 10.0  # forgetting = 1 - period / memory
    period_s: float = 0.01  # regress on means of blocks this long (at most 6 samples)
    # how far the initial estimate may be off (one spread per a, b, d, at the dead zone's
    # noise level: drivectl identify's 95 % half-widths); None: the box's (a guess)
    initial_spread: DiscretePlant | None = None
    # no regression while the speed before and after are both within this of zero: a motor
    # at rest tells nothing a linear model can use (stiction holds it whatever the torque);
    # None: REST_NOISES times the dead zone (the noise level's prior), 0: none
    rest_speed_rad_s: float | None = None
    kind: ClassVar[EstimatorKind] = EstimatorKind.RLS

    @property
    def rest_speed(self) -> float:
        return rest_speed(self.rest_speed_rad_s, self.dead_zone)

    def block_samples(self, sample_time_s: float) -> int:
        """Samples per block of the rls regression: the fewest that last ``period_s``, at most
        ``MAX_BLOCK_SAMPLES`` (1: the regression of every sample, at sample times of
        ``period_s`` and longer)."""
        return max(1, min(MAX_BLOCK_SAMPLES, math.ceil(self.period_s / sample_time_s - 1e-9)))


EstimatorConfig = GradientConfig | RlsConfig  # tagged by ``kind``

REST_NOISES = 3.0  # estimator.rest_speed's default, in dead zones


def rest_speed(given: float | None, dead_zone: float) -> float:
    return REST_NOISES * dead_zone if given is None else given


def with_kind(est: EstimatorConfig, kind: str) -> EstimatorConfig:
    """The same box, initial estimate and dead zone for an estimator of another kind (its own
    settings at their defaults); ``est`` itself if it is of that kind."""
    if est.kind == kind:
        return est
    rest = est.rest_speed_rad_s
    if kind == EstimatorKind.RLS:
        return RlsConfig(
            est.dead_zone, est.initial, est.bounds, est.physical, rest_speed_rad_s=rest
        )
    return GradientConfig(
        est.dead_zone, est.initial, est.bounds, est.physical, rest_speed_rad_s=rest
    )


@dataclass(frozen=True, slots=True)
class ControlConfig:
    torque_limit: float
    input_delay_samples: int
    torque_rate_limit_per_s: float | None
    coulomb_friction: float = 0.0  # command units (identify's -c/b); 0: not compensated


DEFAULT_AXIS_NAME = "axis"  # a single-axis file's axis, unless it says ``name:``


@dataclass(frozen=True, slots=True)
class DriveConfig:
    """One axis: its drive, its loop and its daemon keys."""

    source: str
    sample_time_s: float
    reference_time_constant_s: float
    estimator: EstimatorConfig
    control: ControlConfig
    service: ServiceConfig = field(default_factory=ServiceConfig)
    name: str = DEFAULT_AXIS_NAME


@dataclass(frozen=True, slots=True)
class MachineConfig:
    """A config file: every axis on one CAN bus (a file without ``axes:``: one axis).  The
    bus's keys (``can``, ``can_log``, ``log_interval``) are the file's, the same in every
    axis's ``service``."""

    source: str
    axes: tuple[DriveConfig, ...]

    @property
    def bus(self) -> ServiceConfig:
        """The bus's keys (``can``, ``max_bus_load``, ``can_log``, ``log_interval_s``)."""
        return self.axes[0].service

    def axis(self, name: str) -> DriveConfig:
        for drive in self.axes:
            if drive.name == name:
                return drive
        names = ", ".join(d.name for d in self.axes)
        raise ConfigError(self.source, "axes", f"an axis named one of {names}", repr(name))


def bounds_note(drive: DriveConfig) -> str | None:
    """For a config with (a, b, d) bounds: for which sample time they hold and the motor they
    describe there (one line, said once at start); None with physical_bounds."""
    if drive.estimator.physical is not None:
        return None
    ts = drive.sample_time_s
    return (
        f"note: {drive.source}: estimator.bounds are (a, b, d) for sample_time {ts:g} s only, "
        f"a motor with {implied_motor(drive.estimator.bounds, ts)}; at another sample_time "
        "the same numbers describe another motor (physical_bounds follow it)"
    )


def at_sample_time(drive: DriveConfig, sample_time_s: float) -> DriveConfig:
    """The same controller at another sample time: the box from the motor's ranges at that
    sample time, the initial estimate the same motor's (a config with ``physical_bounds``;
    (a, b, d) bounds hold for one sample time only)."""
    est = drive.estimator
    if est.physical is None:
        raise ConfigError(
            drive.source,
            "estimator.physical_bounds",
            f"physical_bounds, to run at sample_time {sample_time_s!r}",
            "bounds as (a, b, d), which hold for one sample time only",
        )
    box = est.physical.box(sample_time_s)
    initial = box.project(*resample(est.initial, drive.sample_time_s, sample_time_s))
    estimator = replace(est, bounds=box, initial=initial)
    return replace(drive, sample_time_s=sample_time_s, estimator=estimator)


@dataclass(frozen=True, slots=True)
class PlantConfig:
    segments: tuple[MotorSegment, ...]
    measurement_noise_std: float
    process_noise_std: float
    encoder_quantum: float
    input_delay_samples: int
    # what real motors have beyond the first-order model (None: the exact ZOH model)
    mechanics: Mechanics | None = None


class FaultKind(StrEnum):
    """What the emulated drive can be made to do wrong (``faults:`` of a scenario)."""

    DROP_FRAMES = "drop_frames"
    STOP_PUBLISHING = "stop_publishing"
    STUCK_VALUE = "stuck_value"
    NOISE_BURST = "noise_burst"
    CORRUPT_CRC = "corrupt_crc"
    REPLAY_COUNTER = "replay_counter"
    NAN_PAYLOAD = "nan_payload"
    VELOCITY_SPIKE = "velocity_spike"
    LOAD_STEP = "load_step"
    BUS_SILENCE = "bus_silence"
    DRIVE_FAULT = "drive_fault"
    STOP_HEARTBEAT = "stop_heartbeat"  # a drive with a heartbeat of its own (odrive) stops it
    SDO_ABORT = "sdo_abort"  # a CANopen drive aborts the bring-up's write of 0x6060


@dataclass(frozen=True, slots=True)
class FaultSpec:
    """One injected fault: ``kind`` from ``start_s`` for ``duration_s`` (0: one sample)."""

    kind: str
    start_s: float
    duration_s: float
    probability: float = 1.0  # drop_frames: the share dropped (1: a burst)
    magnitude: float = 0.0  # noise_burst: std (rad/s); velocity_spike: rad/s; load_step: N*m

    def active(self, t_s: float, sample_time_s: float) -> bool:
        end = self.start_s + max(self.duration_s, sample_time_s)
        return self.start_s - 1e-9 <= t_s < end - 1e-9


@dataclass(frozen=True, slots=True)
class Scenario:
    source: str
    name: str
    duration_s: float
    sample_time_s: float
    seed: int
    plant: PlantConfig
    reference: ReferenceProfile
    settle_time_s: float
    faults: tuple[FaultSpec, ...] = ()
    # the estimate the controller starts from in this scenario (the sim's; None: the drive
    # config's estimator.initial): a badly wrong start is a scenario of its own
    initial_estimate: DiscretePlant | None = None
    axis: str | None = None  # the config's axis it plays (a scenario file with axes:)

    @property
    def samples(self) -> int:
        return round(self.duration_s / self.sample_time_s)
