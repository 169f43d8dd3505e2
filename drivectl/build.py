"""Build the core loop and the wire profile from a validated config (core knows no config)."""

from __future__ import annotations

import functools
import math
from pathlib import Path
from typing import Any

from drivectl.bus_budget import Load, PeriodicFrame, bus_load, describe, frame_times_s
from drivectl.codec import DrivectlProfile
from drivectl.codec.layout import MessageLayout, compile_database
from drivectl.config import (
    DriveConfig,
    EstimatorConfig,
    GradientConfig,
    MachineConfig,
    RlsConfig,
    Scenario,
)
from drivectl.core.blocks import BlockMeans, block_box, to_block
from drivectl.core.estimators import Estimator, NormalizedGradient
from drivectl.core.loop import AdaptiveLoop, LoopSettings
from drivectl.core.reference_model import ReferenceModel
from drivectl.core.rls import DEFAULT_NOISE_PRIOR, RecursiveLeastSquares, default_covariance
from drivectl.core.zoh import DiscretePlant, ParameterBox
from drivectl.emulator.motor import EmulatedDrive
from drivectl.errors import ConfigError, FrameError
from drivectl.protocols.base import DriveProtocol, WireSettings
from drivectl.protocols.drivectl import DrivectlWire
from drivectl.protocols.registry import emulator_module, protocol_module
from drivectl.service.host import HostLink


def make_estimator(cfg: EstimatorConfig, sample_time_s: float) -> Estimator:
    if isinstance(cfg, GradientConfig):
        return NormalizedGradient(
            cfg.gain, cfg.normalization, cfg.dead_zone, cfg.bounds, cfg.initial
        )
    m = cfg.block_samples(sample_time_s)
    if m == 1:
        return _rls(cfg, sample_time_s, cfg.bounds, cfg.initial, cfg.initial_spread)
    # the block model is the motor sampled at m Ts: its box from the motor's ranges
    # where the config gives them, else one holding every model of the (a, b, d) box
    period_s = m * sample_time_s
    box = block_box(cfg.bounds, m) if cfg.physical is None else cfg.physical.box(period_s)
    spread = (
        None if cfg.initial_spread is None else block_spread(cfg.initial, cfg.initial_spread, m)
    )
    inner = _rls(cfg, period_s, box, box.project(*to_block(cfg.initial, m)), spread)
    return BlockMeans(inner, m, cfg.bounds)


def block_spread(initial: DiscretePlant, spread: DiscretePlant, m: int) -> DiscretePlant:
    """The spread of the block model's (A, B, D) from that of (a, b, d): each one's largest
    change when a, b or d moves by its own spread (a change of a moves all three), and at
    least a relative 1e-12 (a spread below the float resolution of a^m moves nothing)."""
    a, b, d = initial
    base = to_block(initial, m)
    moved = (
        to_block(DiscretePlant(a + spread.a, b, d), m),
        to_block(DiscretePlant(a, b + spread.b, d), m),
        to_block(DiscretePlant(a, b, d + spread.d), m),
    )
    return DiscretePlant(
        *(
            max(max(abs(t[c] - base[c]) for t in moved), SPREAD_FLOOR * max(abs(base[c]), 1.0))
            for c in range(3)
        )
    )


SPREAD_FLOOR = 1e-12  # relative: the least spread of a block estimate


def _rls(
    cfg: RlsConfig,
    period_s: float,
    box: ParameterBox,
    initial: DiscretePlant,
    spread: DiscretePlant | None,
) -> RecursiveLeastSquares:
    # P is the estimates' covariance over the noise variance: the spread at the dead zone's
    # noise level (the noise prior) is P = (spread / dead zone)^2
    noise = cfg.dead_zone if cfg.dead_zone > 0.0 else DEFAULT_NOISE_PRIOR
    start = None if spread is None else tuple((s / noise) ** 2 for s in spread)
    return RecursiveLeastSquares(
        1.0 - period_s / cfg.memory_s,
        cfg.dead_zone,
        box,
        initial,
        default_covariance(box),
        start,
    )


def loop_settings(drive: DriveConfig) -> LoopSettings:
    rate = drive.control.torque_rate_limit_per_s
    return LoopSettings(
        reference_model=ReferenceModel.from_time_constant(
            drive.reference_time_constant_s, drive.sample_time_s
        ),
        torque_limit=drive.control.torque_limit,
        b_floor=drive.estimator.bounds.b_min,
        input_delay_samples=drive.control.input_delay_samples,
        max_command_step=math.inf if rate is None else rate * drive.sample_time_s,
        rest_speed=drive.estimator.rest_speed,
        coulomb=drive.control.coulomb_friction,
    )


def make_loop(drive: DriveConfig, estimator: Estimator | None = None) -> AdaptiveLoop:
    if estimator is None:
        estimator = make_estimator(drive.estimator, drive.sample_time_s)
    return AdaptiveLoop(loop_settings(drive), estimator)


def _read_dbc(path: Path, key: str, source: str) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(source, key, "a readable DBC file", f"{path} ({exc.strerror})") from None


@functools.lru_cache(maxsize=8)
def compiled_dbc(text: str) -> dict[str, MessageLayout]:
    """A DBC's layouts, compiled once per text (cantools takes milliseconds; the layouts are
    read-only, each codec makes its own counters from them)."""
    return compile_database(text)


def _layouts(dbc: Path, key: str, what: str, source: str) -> dict[str, MessageLayout]:
    text = _read_dbc(dbc, key, source)
    try:
        return compiled_dbc(text)
    except FrameError as exc:
        raise ConfigError(source, key, f"a DBC with {what}", str(exc)) from None


def drivectl_codec(dbc: Path, node_id: int, key: str, source: str) -> DrivectlProfile:
    """drivectl's DBC codec (its four messages) for one node; bad files are ConfigErrors."""
    layouts = _layouts(dbc, key, "drivectl's messages", source)
    try:
        return DrivectlProfile(layouts, node_id)
    except FrameError as exc:
        raise ConfigError(source, key, "a DBC with drivectl's messages", str(exc)) from None


def make_profile(wire: DrivectlWire, source: str) -> DrivectlProfile:
    """drivectl's codec of a ``profile: drivectl`` wire (its node, its counter rule)."""
    layouts = _layouts(wire.dbc, "wire.dbc", "drivectl's messages", source)
    try:
        return DrivectlProfile(layouts, wire.node_id, wire.max_counter_delta)
    except FrameError as exc:
        raise ConfigError(source, "wire.dbc", "a DBC with drivectl's messages", str(exc)) from None


def _wire_layouts(wire: WireSettings, source: str) -> dict[str, MessageLayout]:
    return _layouts(wire.dbc, "wire.dbc", f"the {wire.profile} profile's messages", source)


def make_protocol(drive: DriveConfig) -> DriveProtocol:
    """The drive protocol ``wire.profile`` names (``drivectl.protocols.registry``)."""
    wire = drive.service.wire
    layouts = _wire_layouts(wire, drive.source)
    try:
        protocol: DriveProtocol = protocol_module(wire.profile).make(
            layouts, wire, drive.sample_time_s
        )
    except FrameError as exc:
        raise ConfigError(
            drive.source, "wire.dbc", f"a DBC with the {wire.profile} profile's messages", str(exc)
        ) from None
    return protocol


def make_host(drive: DriveConfig) -> HostLink:
    """The controller's Setpoint and ControllerStatus messages (``host:``)."""
    host = drive.service.host
    return HostLink(drivectl_codec(host.dbc, host.node_id, "host.dbc", drive.source))


def make_link(drive: DriveConfig) -> tuple[DriveProtocol, HostLink]:
    """The drive's protocol and the host's messages, checked not to share a CAN id."""
    protocol = make_protocol(drive)
    host = make_host(drive)
    drive_ids = set(protocol.receive_ids) | set(protocol.send_ids)
    shared = sorted(drive_ids & (set(host.receive_ids) | set(host.send_ids)))
    if shared:
        ids = ", ".join(f"0x{i:03X}" for i in shared)
        raise ConfigError(
            drive.source,
            "host.node_id",
            f"a node whose ids the {protocol.name} node {protocol.node_id} does not use",
            f"{drive.service.host.node_id} (both use {ids})",
        )
    return protocol, host


Link = tuple[DriveProtocol, HostLink]


def make_links(machine: MachineConfig) -> tuple[Link, ...]:
    """Every axis's protocol and host messages, checked that no two axes share a CAN id."""
    links = tuple(make_link(drive) for drive in machine.axes)
    owner: dict[int, tuple[int, str]] = {}
    for index, (protocol, host) in enumerate(links):
        drive = machine.axes[index]
        uses = [(i, "wire", f"{protocol.name} node {protocol.node_id}") for i in _ids(protocol)]
        uses += [(i, "host", f"host node {host.node_id}") for i in _ids(host)]
        for can_id, key, what in uses:
            if can_id in owner and owner[can_id][0] != index:
                first, first_what = owner[can_id]
                raise ConfigError(
                    machine.source,
                    f"axes[{index}].{key}.node_id",
                    "CAN ids no other axis uses",
                    f"0x{can_id:03X} used by axis {machine.axes[first].name} ({first_what}) "
                    f"and axis {drive.name} ({what})",
                )
            owner.setdefault(can_id, (index, what))
    return links


def _ids(link: DriveProtocol | HostLink) -> tuple[int, ...]:
    return tuple(sorted(set(link.receive_ids) | set(link.send_ids)))


def expected_load(machine: MachineConfig, links: tuple[Link, ...]) -> Load:
    """The bus load of every axis's periodic frames (the protocol's and ControllerStatus) at
    ``can.bitrate`` (``DEFAULT_BITRATE_BPS`` if unset), CAN FD's data phase at
    ``can.data_bitrate`` when ``can.fd`` is on."""
    frames: list[PeriodicFrame] = []
    several = len(machine.axes) > 1
    for drive, (protocol, host) in zip(machine.axes, links, strict=True):
        own = (
            *protocol.periodic(),
            PeriodicFrame(
                f"ControllerStatus 0x{host.status_id:03X}", 8, drive.service.status_rate_hz
            ),
        )
        for f in own:
            frames.append(f._replace(name=f"{drive.name}: {f.name}") if several else f)
    return bus_load(frames, *bitrates_bps(machine))


def checked_load(machine: MachineConfig, links: tuple[Link, ...]) -> Load:
    """``expected_load``, refused (a ConfigError of one line) over ``can.max_load``."""
    load = expected_load(machine, links)
    limit = machine.bus.max_bus_load
    if load.share > limit:
        raise ConfigError(
            machine.source,
            "can.max_load",
            f"a bus load of at most {limit:.0%} at {describe_bitrate(machine)}",
            describe(load),
        )
    return load


DEFAULT_BITRATE_BPS = 500_000  # when can.bitrate is not set (socketcan takes it from ip link)


def bitrates_bps(machine: MachineConfig) -> tuple[float, float | None]:
    """The nominal bitrate (``can.bitrate``, else ``DEFAULT_BITRATE_BPS``) and, with
    ``can.fd``, the data phase's (``can.data_bitrate``, else the nominal), else None."""
    can_cfg = machine.bus.can
    nominal = float(can_cfg.get("bitrate") or DEFAULT_BITRATE_BPS)
    data = float(can_cfg.get("data_bitrate") or nominal) if can_cfg.get("fd") else None
    return nominal, data


def describe_bitrate(machine: MachineConfig) -> str:
    nominal, data = bitrates_bps(machine)
    unset = "" if machine.bus.can.get("bitrate") else " (can.bitrate not set)"
    fd = "" if data is None else f", CAN FD data phase {data:.0f} bit/s"
    return f"{nominal:.0f} bit/s{unset}{fd}"


def frame_times(machine: MachineConfig) -> tuple[float, ...]:
    """A frame's time on this bus by its length (``bus_budget.frame_times_s``)."""
    return frame_times_s(*bitrates_bps(machine))


def make_emulator(scenario: Scenario, drive: DriveConfig, **options: Any) -> EmulatedDrive:
    """The emulated drive of ``wire.profile`` (its counterpart in ``drivectl.emulator``)."""
    wire = drive.service.wire
    layouts = _wire_layouts(wire, drive.source)
    emulator: EmulatedDrive = emulator_module(wire.profile).make(scenario, layouts, wire, **options)
    return emulator
