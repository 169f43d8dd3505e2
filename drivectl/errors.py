"""One error tree for drivectl.

Every error a user can cause is one line in the cantools form: what, where,
what was expected, what was got.  Each class also inherits from the matching
standard exception, as python-can's tree does, so callers may catch either.
"""

from __future__ import annotations


class DrivectlError(Exception):
    """Base of every error drivectl raises on purpose."""


class ConfigError(DrivectlError, ValueError):
    """A drive config or scenario file is missing, unreadable or invalid.

    Examples: a YAML syntax error, an unknown key, a gain outside (0, 2),
    reference segments out of order.  Rendered as
    ``<file>: <key path>: expected <what>, got <what>``.
    """

    def __init__(self, source: str, path: str, expected: str, got: str) -> None:
        self.source = source
        self.path = path
        self.expected = expected
        self.got = got
        where = f"{source}: {path}" if path else source
        super().__init__(f"{where}: expected {expected}, got {got}")


class FrameError(DrivectlError, ValueError):
    """A CAN frame could not be encoded or decoded (wrong id, DLC, CRC, counter, range)."""


class TransportError(DrivectlError, OSError):
    """The CAN bus could not be opened, or reported bus-off or error-passive."""


class RealtimeError(DrivectlError, OSError):
    """The kernel refused a real-time setting of the config (scheduler, CPUs, locked memory)."""


class SafetyTrip(DrivectlError, RuntimeError):
    """The safety supervisor stopped the loop (a monitor tripped)."""


class IdentifyError(DrivectlError, RuntimeError):
    """``drivectl identify``'s run gave too little to fit: why, and what it had."""


class BringUpError(DrivectlError, RuntimeError):
    """A drive's configuration before the loop failed: one line naming the object, what was
    expected and what came back (an SDO abort by name)."""


class SweepError(DrivectlError, RuntimeError):
    """``drivectl sweep`` cannot go on: its output holds another spec's runs, the cluster
    is unreachable or its workers lack drivectl (one line: which, expected, got)."""
