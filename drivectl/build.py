"""Build the core loop and the wire profile from a validated config (core knows no config)."""

from __future__ import annotations

import math

from drivectl.codec import DrivectlProfile
from drivectl.config import DriveConfig, EstimatorConfig
from drivectl.config_service import WireConfig
from drivectl.core.blocks import BlockMeans, block_box, to_block
from drivectl.core.estimators import Estimator, NormalizedGradient
from drivectl.core.loop import AdaptiveLoop, LoopSettings
from drivectl.core.reference_model import ReferenceModel
from drivectl.core.rls import RecursiveLeastSquares, default_covariance
from drivectl.core.zoh import DiscretePlant, ParameterBox
from drivectl.errors import ConfigError, FrameError


def make_estimator(cfg: EstimatorConfig, sample_time_s: float) -> Estimator:
    if cfg.kind == "normalized_gradient":
        return NormalizedGradient(
            cfg.gain, cfg.normalization, cfg.dead_zone, cfg.bounds, cfg.initial
        )
    if cfg.kind == "rls":
        m = cfg.block_samples(sample_time_s)
        if m == 1:
            return _rls(cfg, sample_time_s, cfg.bounds, cfg.initial)
        # the block model is the motor sampled at m Ts: its box from the motor's ranges
        # where the config gives them, else one holding every model of the (a, b, d) box
        period_s = m * sample_time_s
        box = block_box(cfg.bounds, m) if cfg.physical is None else cfg.physical.box(period_s)
        inner = _rls(cfg, period_s, box, box.project(*to_block(cfg.initial, m)))
        return BlockMeans(inner, m, cfg.bounds)
    raise ValueError(f"unknown estimator kind {cfg.kind!r}")  # config validation prevents this


def _rls(
    cfg: EstimatorConfig, period_s: float, box: ParameterBox, initial: DiscretePlant
) -> RecursiveLeastSquares:
    return RecursiveLeastSquares(
        1.0 - period_s / cfg.memory_s, cfg.dead_zone, box, initial, default_covariance(box)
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
    )


def make_loop(drive: DriveConfig, estimator: Estimator | None = None) -> AdaptiveLoop:
    if estimator is None:
        estimator = make_estimator(drive.estimator, drive.sample_time_s)
    return AdaptiveLoop(loop_settings(drive), estimator)


def make_profile(wire: WireConfig, source: str) -> DrivectlProfile:
    """The wire profile of ``wire`` (reads its DBC file); bad files are ConfigErrors."""
    try:
        text = wire.dbc.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(
            source, "wire.dbc", "a readable DBC file", f"{wire.dbc} ({exc.strerror})"
        ) from None
    try:
        return DrivectlProfile.from_dbc(text, wire.node_id, wire.max_counter_delta)
    except FrameError as exc:
        raise ConfigError(source, "wire.dbc", "a DBC with drivectl's messages", str(exc)) from None
