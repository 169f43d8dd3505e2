"""The controller's own messages to and from a host or PLC, whatever the drive speaks.

Setpoint (host -> controller: velocity reference, enable request, fault reset; sealed
with a counter and a CRC) and ControllerStatus (controller -> bus, informational) are
drivectl's messages of ``config/drivectl.dbc`` on ``host.node_id``'s ids.
"""

from __future__ import annotations

from collections import Counter

from drivectl.codec import ControllerStatus, DrivectlProfile, Setpoint
from drivectl.errors import FrameError
from drivectl.protocols.base import Frame, Rejected


class HostLink:
    __slots__ = ("_codec", "node_id", "setpoint_id", "status_id")

    def __init__(self, codec: DrivectlProfile) -> None:
        self._codec = codec
        self.node_id = codec.node_id
        self.setpoint_id = codec.setpoint_id
        self.status_id = codec.status_id

    @property
    def receive_ids(self) -> tuple[int, ...]:
        return (self.setpoint_id,)

    @property
    def send_ids(self) -> tuple[int, ...]:
        return (self.status_id,)

    def on_frame(self, can_id: int, data: bytes) -> Setpoint | Rejected | None:
        """A Setpoint, a rejection, or None (not a host frame)."""
        if can_id != self.setpoint_id:
            return None
        sp = self._codec.decode_setpoint(can_id, data)
        if sp is None:
            return Rejected("Setpoint", str(self._codec.setpoint_stream.last_reason), 1)
        return sp

    def status(self, status: ControllerStatus) -> Frame:
        return self.status_id, self._codec.encode_status(status)

    def read_status(self, data: bytes) -> ControllerStatus | None:
        """A ControllerStatus frame read back (a recorded log's); None if it is not one."""
        try:
            return self._codec.decode_status(data)
        except FrameError:
            return None

    def rejected(self) -> Counter[str]:
        return Counter(
            {f"Setpoint.{r}": n for r, n in self._codec.setpoint_stream.rejected.items()}
        )
