"""Which modules speak which ``wire.profile``: the one place a new protocol is added.

Each entry names the protocol's module (pure: frames <-> events and intents) and its
emulator counterpart in ``drivectl.emulator``.  Both are imported when first asked for,
so a daemon loads only the protocol it speaks.
"""

from __future__ import annotations

import importlib
from typing import Any, NamedTuple


class Entry(NamedTuple):
    # module with ``parse_wire(node, base_dir)`` (its ``wire:`` keys) and
    # ``make(layouts, wire, sample_time_s) -> DriveProtocol``
    protocol: str
    # module with ``make(scenario, layouts, wire, **options) -> EmulatedDrive``
    emulator: str


PROTOCOLS: dict[str, Entry] = {
    "drivectl": Entry("drivectl.protocols.drivectl", "drivectl.emulator.drive"),
    "odrive": Entry("drivectl.protocols.odrive", "drivectl.emulator.odrive"),
    "cia402": Entry("drivectl.protocols.cia402", "drivectl.emulator.cia402"),
}


def protocol_module(profile: str) -> Any:
    return importlib.import_module(PROTOCOLS[profile].protocol)


def emulator_module(profile: str) -> Any:
    return importlib.import_module(PROTOCOLS[profile].emulator)
