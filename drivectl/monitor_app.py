"""``drivectl monitor``: a live terminal dashboard (textual) of what the bus carries, per
axis: the supervisor's state and fault code, the drive's own state, speed (a scrolling
plot), reference, torque, estimates, frame rates, rejected frames by reason, and the bus
load.  It only listens.  ``f`` freezes the view (the frames are still read), ``q`` quits;
it runs in any terminal, over SSH too.

The frames come from a reader thread (``read_bus``) into the model
(``monitor_model.Watch``) under a lock; the screen takes a snapshot a few times a second.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any, ClassVar

from textual.app import App, ComposeResult
from textual.containers import Vertical
from textual.widgets import Footer, Header, Sparkline, Static

from drivectl.monitor_model import AxisSnapshot, BusSnapshot, Watch

REFRESH_S = 0.25


def _number(value: float | None, unit: str, digits: int = 3) -> str:
    return "-" if value is None else f"{value:.{digits}f} {unit}"


def axis_text(a: AxisSnapshot) -> str:
    """An axis's lines on the screen."""
    estimates = "-"
    if a.estimates is not None:
        estimates = "a {:.5f}  b {:.5f}  d {:.5f}".format(*a.estimates)
    rates = "  ".join(f"{role} {rate:.0f}" for role, rate in a.rates_hz.items())
    rejected = ", ".join(f"{k} {v}" for k, v in sorted(a.rejected.items())) or "none"
    return "\n".join(
        (
            f"axis {a.name} ({a.protocol})   supervisor {a.state} (fault {a.fault})",
            f"drive: {a.drive}",
            f"speed {_number(a.speed_rad_s, 'rad/s')}   reference "
            f"{_number(a.reference_rad_s, 'rad/s')}   torque {_number(a.torque_nm, 'N m')}",
            f"estimates {estimates}   {a.flags}",
            f"frames/s: {rates}   rejected: {rejected}",
            "seen: " + ("; ".join(a.transitions[-4:]) or "no ControllerStatus yet"),
        )
    )


def bus_text(bus: BusSnapshot) -> str:
    return (
        f"bus load {bus.load * 100:.1f} % (last second, worst-case stuffing)   "
        f"frames {bus.frames}   on ids no axis uses {bus.unknown}"
    )


class MonitorApp(App[None]):
    CSS = """
    .axis { height: auto; border: round $accent; padding: 0 1; }
    Sparkline { height: 3; }
    #bus { padding: 0 1; }
    """
    BINDINGS: ClassVar[list[Any]] = [("f", "freeze", "freeze / go on"), ("q", "quit", "quit")]

    def __init__(
        self,
        watch: Watch,
        lock: threading.Lock,
        clock: Callable[[], float] = time.time,
        refresh_s: float = REFRESH_S,
    ) -> None:
        super().__init__()
        self.model = watch
        self.lock = lock
        self.clock = clock
        self.refresh_s = refresh_s
        self.paused = False

    def compose(self) -> ComposeResult:
        yield Header()
        for i in range(len(self.model.axes)):
            with Vertical(classes="axis"):
                yield Static(id=f"axis-{i}")
                yield Sparkline([], id=f"speed-{i}")
        yield Static(id="bus")
        yield Footer()

    def on_mount(self) -> None:
        self.title = "drivectl monitor"
        self.sub_title = "listening (it never sends)"
        self.set_interval(self.refresh_s, self.refresh_view)
        self.refresh_view()

    def refresh_view(self) -> None:
        if self.paused:
            return
        with self.lock:
            snap = self.model.snapshot(self.clock())
        for i, a in enumerate(snap.axes):
            self.query_one(f"#axis-{i}", Static).update(axis_text(a))
            self.query_one(f"#speed-{i}", Sparkline).data = list(a.speeds)
        self.query_one("#bus", Static).update(bus_text(snap.bus))

    def action_freeze(self) -> None:
        self.paused = not self.paused
        self.sub_title = "FROZEN (f: go on)" if self.paused else "listening (it never sends)"
        if not self.paused:
            self.refresh_view()


def read_bus(transport: Any, watch: Watch, lock: threading.Lock, stop: threading.Event) -> None:
    """The reader thread: every frame the transport receives into the model, until stop."""
    while not stop.is_set():
        frame = transport.recv(0.1)
        if frame is None or frame.is_error:
            continue
        with lock:
            watch.on_frame(frame.can_id, frame.data, frame.timestamp_s)
