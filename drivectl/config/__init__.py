"""Drive configs and scenarios: read once from YAML (``load``, the only YAML import),
validated key by key (``schema``), into frozen dataclasses (``model``, ``service``).

Every bad input raises ``ConfigError`` with one line: ``<file>: <key path>: expected
<what>, got <what>``.
"""

from drivectl.config.load import (
    load_config,
    load_drive_config,
    load_scenario,
    load_scenarios,
    read_yaml,
)
from drivectl.config.model import (
    MAX_BLOCK_SAMPLES,
    ControlConfig,
    DriveConfig,
    EstimatorConfig,
    EstimatorKind,
    FaultKind,
    FaultSpec,
    GradientConfig,
    MachineConfig,
    PlantConfig,
    RlsConfig,
    Scenario,
    at_sample_time,
    bounds_note,
    with_kind,
)

__all__ = [
    "MAX_BLOCK_SAMPLES",
    "ControlConfig",
    "DriveConfig",
    "EstimatorConfig",
    "EstimatorKind",
    "FaultKind",
    "FaultSpec",
    "GradientConfig",
    "MachineConfig",
    "PlantConfig",
    "RlsConfig",
    "Scenario",
    "at_sample_time",
    "bounds_note",
    "load_config",
    "load_drive_config",
    "load_scenario",
    "load_scenarios",
    "read_yaml",
    "with_kind",
]
