"""Every axis on one bus: frames routed to their axis by CAN id, and the safety group.

Pure, like the Controller it holds one of per axis: no I/O, the time an argument.  The
daemon and the simulator both drive their axes through it, so routing and the group
policy have one implementation.

Routing is a dict from CAN id to axis (O(1) per frame, whatever the number of axes); the
ids are each axis's protocol's and host's, checked unique across axes when the config was
built (``build.make_links``).  The group (``safety.group: all``, the default): when one
member stops of its own accord (``Handled.stopped``: into the stop ramp, SAFE_STOP or
FAULT), every other member stops by its own stop mode (``Controller.group_stop``); an
axis with ``group: axis`` neither stops the others nor is stopped by them.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from drivectl.build import Link
from drivectl.config import DriveConfig, MachineConfig
from drivectl.config.service import SafetyGroup
from drivectl.core.estimators import Estimator
from drivectl.protocols.base import Note, Severity
from drivectl.service.controller import Controller, Experiment, Handled
from drivectl.service.reference_source import ReferenceSource

ReferenceFactory = Callable[[DriveConfig], ReferenceSource]


class Axis:
    """One axis: its config, its controller and its place in ``Axes``."""

    __slots__ = ("controller", "drive", "grouped", "index", "name")

    def __init__(self, index: int, drive: DriveConfig, controller: Controller) -> None:
        self.index = index
        self.drive = drive
        self.name = drive.name
        self.controller = controller
        self.grouped = drive.service.safety.group is SafetyGroup.ALL


class Axes:
    __slots__ = ("axes", "route")

    def __init__(
        self,
        machine: MachineConfig,
        links: Sequence[Link],
        references: Sequence[ReferenceSource],
        estimators: Sequence[Estimator | None] | None = None,
        experiments: Sequence[Experiment | None] | None = None,
    ) -> None:
        """``links``: ``build.make_links(machine)``; ``references``, ``estimators`` and
        ``experiments``: one per axis, in ``machine.axes``'s order (``estimators``: the
        simulator's seam; ``experiments``: identify's)."""
        n = len(machine.axes)
        chosen = list(estimators) if estimators is not None else [None] * n
        runs = list(experiments) if experiments is not None else [None] * n
        self.axes: tuple[Axis, ...] = tuple(
            Axis(i, drive, Controller(drive, protocol, host, reference, estimator, experiment))
            for i, (drive, (protocol, host), reference, estimator, experiment) in enumerate(
                zip(machine.axes, links, references, chosen, runs, strict=True)
            )
        )
        self.route: dict[int, Axis] = {
            can_id: axis for axis in self.axes for can_id in axis.controller.receive_ids
        }

    @property
    def receive_ids(self) -> tuple[int, ...]:
        return tuple(self.route)

    def __len__(self) -> int:
        return len(self.axes)

    def group_stop(
        self, origin: Axis, handled: Handled, now_s: float
    ) -> list[tuple[Axis, Handled]]:
        """``origin`` stopped in ``handled``: each other member of its group stops now (what
        each of them sends and says), or nothing if ``origin`` stands alone."""
        stopped = handled.stopped
        if stopped is None or not origin.grouped:
            return []
        out: list[tuple[Axis, Handled]] = []
        cause = f"{stopped.after.name} on {stopped.trigger.value}"
        members = [a for a in self.axes if a is not origin and a.grouped]
        if members:
            names = ", ".join(a.name for a in members)
            note = Note(Severity.WARNING, f"group stop: axis {origin.name} ({cause}) stops {names}")
            out.append((origin, Handled([], None, [note], None)))
        for axis in members:
            out.append((axis, axis.controller.group_stop(now_s)))
        return out
