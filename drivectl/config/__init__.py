"""Drive configs and scenarios: read once from YAML (``load``, the only YAML import),
validated key by key (``schema``), into frozen dataclasses (``model``, ``service``).

Every bad input raises ``ConfigError`` with one line: ``<file>: <key path>: expected
<what>, got <what>``.
"""

from drivectl.config.load import (
    config_from,
    load_config,
    load_config_with,
    load_drive_config,
    load_scenario,
    load_scenarios,
    read_yaml,
    scenarios_from,
    yaml_text,
    yaml_value,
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
    "config_from",
    "load_config",
    "load_config_with",
    "load_drive_config",
    "load_scenario",
    "load_scenarios",
    "read_yaml",
    "scenarios_from",
    "with_kind",
    "yaml_text",
    "yaml_value",
]
