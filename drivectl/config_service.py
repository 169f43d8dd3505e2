"""The daemon's config keys (bus, wire profile, reference source, enabling, outputs).

Parsed from the validated YAML tree that ``drivectl.config`` read; no YAML here.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from drivectl.config_reference import reference_profile
from drivectl.config_schema import Node
from drivectl.core.reference import ReferenceProfile
from drivectl.errors import ConfigError

WIRE_PROFILES = ("drivectl",)
REFERENCE_SOURCES = ("profile", "can")
ENABLE_POLICIES = ("on_start", "on_setpoint")
CAN_LOG_SUFFIXES = (".log", ".asc", ".blf")
SERVICE_KEYS = (
    "can",
    "wire",
    "reference",
    "enable",
    "status_rate",
    "telemetry",
    "can_log",
    "log_interval",
)


@dataclass(frozen=True, slots=True)
class WireConfig:
    profile: str = "drivectl"
    dbc: Path = Path("drivectl.dbc")
    node_id: int = 1
    max_counter_delta: int = 2


@dataclass(frozen=True, slots=True)
class ReferenceConfig:
    source: str = "profile"
    profile: ReferenceProfile | None = None
    setpoint_timeout_s: float = 0.1  # a setpoint older than this is stale: hold it ...
    stale_hold_s: float = 0.5  # ... this long, then ramp to zero
    stale_ramp_rad_s2: float = 20.0


@dataclass(frozen=True, slots=True)
class ServiceConfig:
    can: dict[str, Any] = field(
        default_factory=lambda: {"interface": "socketcan", "channel": "can0"}
    )
    wire: WireConfig = field(default_factory=WireConfig)
    reference: ReferenceConfig = field(default_factory=ReferenceConfig)
    enable: str = "on_start"
    status_rate_hz: float = 10.0
    telemetry: Path | None = None
    can_log: Path | None = None
    log_interval_s: float = 5.0


def _path(node: Node, base: Path) -> Path:
    p = Path(node.string())
    return p if p.is_absolute() else base / p


def parse_service(root: Node, base_dir: Path) -> ServiceConfig:
    """The optional daemon keys of a drive config; ``base_dir`` resolves relative paths."""
    defaults = ServiceConfig()
    can_cfg = defaults.can
    if "can" in root:
        node = root["can"]
        if not isinstance(node.value, dict) or "interface" not in node.value:
            raise node.fail("a mapping of python-can Bus arguments with 'interface'")
        can_cfg = dict(node.value)

    wire = defaults.wire
    if "wire" in root:
        w = root["wire"]
        w.keys(required=(), optional=("profile", "dbc", "node_id", "max_counter_delta"))
        wire = WireConfig(
            profile=w["profile"].choice(WIRE_PROFILES) if "profile" in w else wire.profile,
            dbc=_path(w["dbc"], base_dir) if "dbc" in w else base_dir / wire.dbc,
            node_id=w["node_id"].integer(ge=1, le=127) if "node_id" in w else wire.node_id,
            max_counter_delta=(
                w["max_counter_delta"].integer(ge=1, le=15)
                if "max_counter_delta" in w
                else wire.max_counter_delta
            ),
        )
    else:
        wire = WireConfig(dbc=base_dir / wire.dbc)

    reference = defaults.reference
    if "reference" in root:
        r = root["reference"]
        r.keys(
            required=("source",),
            optional=("profile", "setpoint_timeout", "stale_hold", "stale_ramp"),
        )
        source = r["source"].choice(REFERENCE_SOURCES)
        profile = None
        if source == "profile":
            if "profile" not in r:
                raise ConfigError(
                    r.source,
                    r.child_path("profile"),
                    "a list of segments for source: profile",
                    "nothing",
                )
            profile = reference_profile(r["profile"], None)
        reference = ReferenceConfig(
            source=source,
            profile=profile,
            setpoint_timeout_s=(
                r["setpoint_timeout"].number(gt=0.0)
                if "setpoint_timeout" in r
                else reference.setpoint_timeout_s
            ),
            stale_hold_s=(
                r["stale_hold"].number(ge=0.0) if "stale_hold" in r else reference.stale_hold_s
            ),
            stale_ramp_rad_s2=(
                r["stale_ramp"].number(gt=0.0) if "stale_ramp" in r else reference.stale_ramp_rad_s2
            ),
        )

    can_log = None
    if "can_log" in root and root["can_log"].value is not None:
        can_log = _path(root["can_log"], base_dir)
        if can_log.suffix not in CAN_LOG_SUFFIXES:
            raise root["can_log"].fail(
                "a file name ending in " + ", ".join(CAN_LOG_SUFFIXES), repr(str(can_log))
            )
    telemetry = None
    if "telemetry" in root and root["telemetry"].value is not None:
        telemetry = _path(root["telemetry"], base_dir)

    return ServiceConfig(
        can=can_cfg,
        wire=wire,
        reference=reference,
        enable=root["enable"].choice(ENABLE_POLICIES) if "enable" in root else defaults.enable,
        status_rate_hz=(
            root["status_rate"].number(gt=0.0, le=1000.0)
            if "status_rate" in root
            else defaults.status_rate_hz
        ),
        telemetry=telemetry,
        can_log=can_log,
        log_interval_s=(
            root["log_interval"].number(gt=0.0)
            if "log_interval" in root
            else defaults.log_interval_s
        ),
    )
