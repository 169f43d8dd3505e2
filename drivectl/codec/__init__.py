"""Wire profiles: pure frames <-> typed values.  Today drivectl's own DBC profile."""

from drivectl.codec.e2e import Reason
from drivectl.codec.profile import (
    LATCH_MODES,
    ControllerStatus,
    DrivectlProfile,
    DriveFeedback,
    Setpoint,
    TorqueCommand,
    compile_dbc,
)

__all__ = [
    "LATCH_MODES",
    "ControllerStatus",
    "DriveFeedback",
    "DrivectlProfile",
    "Reason",
    "Setpoint",
    "TorqueCommand",
    "compile_dbc",
]
